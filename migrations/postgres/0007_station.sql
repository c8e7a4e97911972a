-- The station (a treatment room's boards) that recorded a session, by its
-- name: a server holds several, and the lists say which room it was.
ALTER TABLE sessions ADD COLUMN station TEXT NOT NULL DEFAULT '';
