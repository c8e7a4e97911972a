//! Failed-login limits: per username (an attack on one account) and per
//! client address (one client trying many accounts), over a sliding window.
//! Kept in memory: a restart forgets them, which costs an attacker a
//! restart of our server they cannot cause.

use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::Mutex;
use std::time::{Duration, Instant};

pub const WINDOW: Duration = Duration::from_secs(15 * 60);
pub const PER_USER: usize = 5;
pub const PER_ADDRESS: usize = 20;

#[derive(Default)]
pub struct Limiter {
    users: Mutex<HashMap<String, Vec<Instant>>>,
    addresses: Mutex<HashMap<IpAddr, Vec<Instant>>>,
}

fn prune(v: &mut Vec<Instant>, now: Instant) {
    v.retain(|t| now.duration_since(*t) < WINDOW);
}

/// Seconds until the oldest failure leaves the window, if `limit` are in it.
fn blocked<K: std::hash::Hash + Eq>(
    map: &mut HashMap<K, Vec<Instant>>,
    key: K,
    limit: usize,
    now: Instant,
) -> Option<u64> {
    let v = map.get_mut(&key)?;
    prune(v, now);
    (v.len() >= limit).then(|| (WINDOW - now.duration_since(v[0])).as_secs() + 1)
}

impl Limiter {
    /// `Err(seconds)` when this username or address must wait.
    pub fn check(&self, username: &str, addr: Option<IpAddr>) -> Result<(), u64> {
        let now = Instant::now();
        let u = blocked(&mut self.users.lock().unwrap(), username.to_lowercase(), PER_USER, now);
        let a = addr.and_then(|a| blocked(&mut self.addresses.lock().unwrap(), a, PER_ADDRESS, now));
        match u.max(a) {
            Some(s) => Err(s),
            None => Ok(()),
        }
    }

    pub fn failed(&self, username: &str, addr: Option<IpAddr>) {
        let now = Instant::now();
        let mut users = self.users.lock().unwrap();
        // Bounded memory under a spray of random usernames.
        if users.len() > 10_000 {
            users.retain(|_, v| {
                prune(v, now);
                !v.is_empty()
            });
        }
        users.entry(username.to_lowercase()).or_default().push(now);
        drop(users);
        if let Some(a) = addr {
            self.addresses.lock().unwrap().entry(a).or_default().push(now);
        }
    }

    pub fn succeeded(&self, username: &str) {
        self.users.lock().unwrap().remove(&username.to_lowercase());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn five_failures_block_the_username_not_others() {
        let l = Limiter::default();
        let ip: IpAddr = "127.0.0.1".parse().unwrap();
        for _ in 0..PER_USER {
            assert!(l.check("ana", Some(ip)).is_ok());
            l.failed("ana", Some(ip));
        }
        let wait = l.check("Ana", Some(ip)).unwrap_err();
        assert!(wait > 800 && wait <= 901, "{wait}");
        assert!(l.check("bruno", Some(ip)).is_ok());
        l.succeeded("ana");
        assert!(l.check("ana", Some(ip)).is_ok());
    }

    #[test]
    fn many_usernames_from_one_address_block_the_address() {
        let l = Limiter::default();
        let ip: IpAddr = "10.0.0.7".parse().unwrap();
        for i in 0..PER_ADDRESS {
            l.failed(&format!("user{i}"), Some(ip));
        }
        assert!(l.check("someone", Some(ip)).is_err());
        assert!(l.check("someone", Some("10.0.0.8".parse().unwrap())).is_ok());
    }
}
