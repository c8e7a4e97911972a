-- How each audited caller proved who they are: 'session' (a login),
-- 'token' (a personal API token), '' (not authenticated: a failed login,
-- entries from before this column).
ALTER TABLE audit_log ADD COLUMN via TEXT NOT NULL DEFAULT '';
