//! **Where a sample is stored**, and how it comes back out.
//! * [`store`] — the database (SQLite or PostgreSQL; all SQL is here);
//! * [`recorder`] — a recording's rows, committed a chunk at a time;
//! * [`setup`] — the device set-up stored with each session;
//! * [`export`] — sessions as CSV;
//! * [`summary`] — a session's range of motion;
//! * [`csv`] — the CSV layouts shared by the exports and the offline tools.
pub mod csv;
pub mod export;
pub mod recorder;
pub mod setup;
pub mod store;
pub mod summary;
