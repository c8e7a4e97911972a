-- A finished session's range of motion over its trusted joint angles,
-- JSON {"min_deg","max_deg","rom_deg"}: kept by the recording as it goes
-- (or computed once from the stored angles), so lists and a patient's
-- progress do not re-read whole sessions. NULL: not known yet.
ALTER TABLE sessions ADD COLUMN range_of_motion TEXT;
