-- Patients as a clinic records them (issue 19): sex (for norms given by
-- sex, and the report) and the diagnosis; `side` is the affected side.
-- Sessions carry the side measured, the movement assessed and, for an
-- exercise, its target and (from Stop) what was counted, as JSON. Values are
-- the lower-case names of `gonio::store::clinical`'s enums.
ALTER TABLE patients ADD COLUMN sex TEXT NOT NULL DEFAULT 'unspecified';
ALTER TABLE patients ADD COLUMN diagnosis TEXT NOT NULL DEFAULT '';
ALTER TABLE sessions ADD COLUMN side TEXT;
ALTER TABLE sessions ADD COLUMN movement TEXT NOT NULL DEFAULT 'flexion_extension';
ALTER TABLE sessions ADD COLUMN exercise TEXT;
