//! Limits on guessing passwords (and the setup secret), in memory: a
//! restart forgets them, which costs an attacker a restart of our server
//! they cannot cause.
//!
//! * **Per account and address**: failures make that pair wait, longer
//!   each time (none for the first [`FREE_FAILURES`], then 1 s, 2 s, 4 s …
//!   up to [`MAX_DELAY`]). An attacker elsewhere cannot lock the real user
//!   out: the real user's own address has its own count. A success clears
//!   the pair; so does an admin's unlock.
//! * **Per address**: at most [`PER_ADDRESS`] attempts in [`ADDRESS_WINDOW`],
//!   counted *before* any password is hashed, under one lock, so a burst of
//!   parallel requests gets that many hashes at most and `429` for the rest
//!   at once. A successful login gives its attempt back.

use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::Mutex;
use std::time::{Duration, Instant};

pub const FREE_FAILURES: u32 = 3;
pub const MAX_DELAY: Duration = Duration::from_secs(15 * 60);
/// A pair's failures older than this are forgotten.
pub const FORGET_AFTER: Duration = Duration::from_secs(15 * 60);
pub const PER_ADDRESS: usize = 20;
pub const ADDRESS_WINDOW: Duration = Duration::from_secs(60);
/// Entries kept at most (a spray of random usernames stays bounded).
const MAX_ENTRIES: usize = 10_000;

#[derive(Clone, Copy, Debug)]
struct Pair {
    failures: u32,
    last: Instant,
    until: Instant,
}

#[derive(Default)]
struct State {
    pairs: HashMap<(String, Option<IpAddr>), Pair>,
    addresses: HashMap<IpAddr, Vec<Instant>>,
}

#[derive(Default)]
pub struct Limiter {
    state: Mutex<State>,
}

/// One counted attempt; hand it back with its outcome.
#[derive(Debug)]
pub struct Attempt {
    key: (String, Option<IpAddr>),
    at: Instant,
}

fn delay(failures: u32) -> Duration {
    match failures.checked_sub(FREE_FAILURES + 1) {
        None => Duration::ZERO,
        Some(k) => Duration::from_secs(1u64 << k.min(20)).min(MAX_DELAY),
    }
}

fn wait_s(d: Duration) -> u64 {
    d.as_secs() + u64::from(d.subsec_nanos() > 0)
}

impl Limiter {
    /// Counts an attempt of `username` from `addr`, or `Err(seconds)` to
    /// wait first. Nothing may be hashed for a request refused here.
    pub fn begin(&self, username: &str, addr: Option<IpAddr>) -> Result<Attempt, u64> {
        let now = Instant::now();
        let mut st = self.state.lock().unwrap();
        let key = (username.to_lowercase(), addr);
        if let Some(p) = st.pairs.get(&key) {
            if p.until > now {
                return Err(wait_s(p.until - now));
            }
        }
        if let Some(a) = addr {
            let v = st.addresses.entry(a).or_default();
            v.retain(|t| now.duration_since(*t) < ADDRESS_WINDOW);
            if v.len() >= PER_ADDRESS {
                return Err(wait_s(ADDRESS_WINDOW - now.duration_since(v[0])).max(1));
            }
            v.push(now);
        }
        if st.pairs.len() + st.addresses.len() > MAX_ENTRIES {
            st.pairs.retain(|_, p| now.duration_since(p.last) < FORGET_AFTER || p.until > now);
            st.addresses.retain(|_, v| v.iter().any(|t| now.duration_since(*t) < ADDRESS_WINDOW));
        }
        Ok(Attempt { key, at: now })
    }

    /// The password was wrong: the pair waits longer next time.
    pub fn failed(&self, a: Attempt) {
        let now = Instant::now();
        let mut st = self.state.lock().unwrap();
        let p = st.pairs.entry(a.key).or_insert(Pair { failures: 0, last: now, until: now });
        if now.duration_since(p.last) >= FORGET_AFTER {
            p.failures = 0;
        }
        p.failures += 1;
        p.last = now;
        p.until = now + delay(p.failures);
    }

    /// The password was right: the pair starts afresh and the attempt does
    /// not count against the address.
    pub fn succeeded(&self, a: Attempt) {
        self.give_back(&a);
        self.state.lock().unwrap().pairs.remove(&a.key);
    }

    /// Nothing was tried after all (the server was too busy to hash).
    pub fn abandoned(&self, a: Attempt) {
        self.give_back(&a);
    }

    fn give_back(&self, a: &Attempt) {
        if let Some(addr) = a.key.1 {
            if let Some(v) = self.state.lock().unwrap().addresses.get_mut(&addr) {
                if let Some(i) = v.iter().position(|t| *t == a.at) {
                    v.remove(i);
                }
            }
        }
    }

    /// An admin's unlock: every address may try this account again at once.
    /// Returns how many addresses were waiting.
    pub fn unlock(&self, username: &str) -> usize {
        let name = username.to_lowercase();
        let mut st = self.state.lock().unwrap();
        let before = st.pairs.len();
        st.pairs.retain(|(u, _), _| *u != name);
        before - st.pairs.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failures_delay_the_pair_more_each_time_and_not_other_addresses() {
        let l = Limiter::default();
        let attacker: IpAddr = "10.0.0.9".parse().unwrap();
        let user: IpAddr = "10.0.0.2".parse().unwrap();
        for _ in 0..FREE_FAILURES {
            let a = l.begin("ana", Some(attacker)).expect("free failures");
            l.failed(a);
        }
        let a = l.begin("Ana", Some(attacker)).expect("after the free failures, one more try");
        l.failed(a);
        assert_eq!(l.begin("ana", Some(attacker)).unwrap_err(), 1, "then 1 s");
        // The real user, from their own address, is not held up at all.
        let ok = l.begin("ana", Some(user)).expect("another address");
        l.succeeded(ok);
        assert_eq!(delay(FREE_FAILURES), Duration::ZERO);
        assert_eq!(delay(FREE_FAILURES + 2), Duration::from_secs(2));
        assert_eq!(delay(FREE_FAILURES + 6), Duration::from_secs(32));
        assert_eq!(delay(100), MAX_DELAY);
        // An admin's unlock clears the attacker's pair too.
        assert_eq!(l.unlock("ANA"), 1);
        assert!(l.begin("ana", Some(attacker)).is_ok());
    }

    #[test]
    fn attempts_are_counted_per_address_before_any_hashing() {
        let l = Limiter::default();
        let ip: IpAddr = "10.0.0.7".parse().unwrap();
        // Twenty attempts in flight (none finished): the next is refused.
        let held: Vec<_> = (0..PER_ADDRESS).map(|i| l.begin(&format!("user{i}"), Some(ip)).unwrap()).collect();
        assert!(l.begin("someone", Some(ip)).is_err());
        assert!(l.begin("someone", Some("10.0.0.8".parse().unwrap())).is_ok());
        // One finished well and one was abandoned: two places again.
        let mut held = held.into_iter();
        l.succeeded(held.next().unwrap());
        l.abandoned(held.next().unwrap());
        assert!(l.begin("a", Some(ip)).is_ok());
        assert!(l.begin("b", Some(ip)).is_ok());
        assert!(l.begin("c", Some(ip)).is_err());
    }
}
