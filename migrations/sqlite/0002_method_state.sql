-- The joint-angle method's state when the recording started (reference
-- pose, drift correction): with it, re-processing a session from its raw
-- samples gives back exactly the angles recorded live.
ALTER TABLE sessions ADD COLUMN method_state TEXT NOT NULL DEFAULT '{}';
