//! The caps on what clients hold: open connections and stream sessions,
//! for the whole daemon and per client address.
//!
//! A connection takes a [`ConnectionSlot`] when it is accepted and holds it
//! until its socket closes; a WebSocket keeps its connection's slot after
//! the upgrade. A stream session (`/v1/stream`, `/foxglove`,
//! `/v1/estimates/stream`) also takes a [`SessionSlot`] for its life. A slot
//! that cannot be had is refused; the API answers 503 with `Retry-After`
//! ([`RETRY_AFTER_S`]).
//!
//! Client addresses are counted as IPv4 addresses and, for IPv6, by /64
//! prefix (one host usually owns a whole /64).

use std::collections::HashMap;
use std::net::{IpAddr, SocketAddr};
use std::sync::{Arc, Mutex, PoisonError};

use prometheus_client::metrics::gauge::Gauge;

use super::metrics::{Endpoint, Metrics, Refused};
use crate::config::NetLimits;

/// Seconds a refused client is asked to wait before trying again.
pub const RETRY_AFTER_S: u32 = 5;

/// A client address as counted: IPv4 (an IPv4-mapped IPv6 address is its
/// IPv4 address) or the /64 an IPv6 address is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AddressKey {
    V4(u32),
    V6Prefix(u64),
}

impl AddressKey {
    pub fn of(ip: IpAddr) -> AddressKey {
        match ip {
            IpAddr::V4(a) => AddressKey::V4(u32::from(a)),
            IpAddr::V6(a) => match a.to_ipv4_mapped() {
                Some(v4) => AddressKey::V4(u32::from(v4)),
                None => AddressKey::V6Prefix((u128::from(a) >> 64) as u64),
            },
        }
    }
}

/// Open slots in total and per address, under two caps.
#[derive(Debug)]
struct Counts {
    max: usize,
    max_per_address: usize,
    total: usize,
    per: HashMap<AddressKey, usize>,
}

impl Counts {
    fn new(max: usize, max_per_address: usize) -> Counts {
        Counts {
            max,
            max_per_address,
            total: 0,
            per: HashMap::new(),
        }
    }

    fn take(&mut self, key: Option<AddressKey>) -> Result<(), Refused> {
        if self.total >= self.max {
            return Err(Refused::Limit);
        }
        if let Some(k) = key {
            let n = self.per.entry(k).or_insert(0);
            if *n >= self.max_per_address {
                return Err(Refused::AddressLimit);
            }
            *n += 1;
        }
        self.total += 1;
        Ok(())
    }

    fn give_back(&mut self, key: Option<AddressKey>) {
        self.total = self.total.saturating_sub(1);
        if let Some(k) = key
            && let Some(n) = self.per.get_mut(&k)
        {
            *n -= 1;
            if *n == 0 {
                self.per.remove(&k);
            }
        }
    }
}

/// The daemon's connection and session counts.
#[derive(Debug)]
pub struct Limits {
    pub net: NetLimits,
    connections: Mutex<Counts>,
    sessions: Mutex<Counts>,
    metrics: Arc<Metrics>,
}

fn lock(m: &Mutex<Counts>) -> std::sync::MutexGuard<'_, Counts> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl Limits {
    pub fn new(net: NetLimits, metrics: Arc<Metrics>) -> Limits {
        Limits {
            connections: Mutex::new(Counts::new(
                net.max_connections,
                net.max_connections_per_address,
            )),
            sessions: Mutex::new(Counts::new(net.max_sessions, net.max_sessions_per_address)),
            net,
            metrics,
        }
    }

    pub fn metrics(&self) -> &Metrics {
        &self.metrics
    }

    /// A slot for a connection from `peer`, or why not (counted).
    pub fn connection(self: &Arc<Self>, peer: IpAddr) -> Result<ConnectionSlot, Refused> {
        let key = AddressKey::of(peer);
        match lock(&self.connections).take(Some(key)) {
            Ok(()) => {
                self.metrics.connections.inc();
                Ok(ConnectionSlot {
                    limits: self.clone(),
                    key,
                })
            }
            Err(why) => {
                self.metrics.connection_refused(why);
                Err(why)
            }
        }
    }

    /// A slot for a stream session of `endpoint` from `peer` (`None`: a
    /// request that did not come through the daemon's listener), or why not
    /// (counted).
    pub fn session(
        self: &Arc<Self>,
        peer: Option<IpAddr>,
        endpoint: Endpoint,
    ) -> Result<SessionSlot, Refused> {
        let key = peer.map(AddressKey::of);
        match lock(&self.sessions).take(key) {
            Ok(()) => {
                let open = self.metrics.sessions(endpoint);
                open.inc();
                Ok(SessionSlot {
                    limits: self.clone(),
                    key,
                    open,
                })
            }
            Err(why) => {
                self.metrics.session_refused(why);
                Err(why)
            }
        }
    }
}

/// An open connection, counted until dropped.
#[derive(Debug)]
pub struct ConnectionSlot {
    limits: Arc<Limits>,
    key: AddressKey,
}

impl Drop for ConnectionSlot {
    fn drop(&mut self) {
        lock(&self.limits.connections).give_back(Some(self.key));
        self.limits.metrics.connections.dec();
    }
}

/// An open stream session, counted until dropped.
#[derive(Debug)]
pub struct SessionSlot {
    limits: Arc<Limits>,
    key: Option<AddressKey>,
    open: Gauge,
}

impl Drop for SessionSlot {
    fn drop(&mut self) {
        lock(&self.limits.sessions).give_back(self.key);
        self.open.dec();
    }
}

/// What the listener attaches to every request: the client's address and
/// its connection's slot (which an upgraded WebSocket keeps).
#[derive(Debug, Clone)]
pub struct Peer {
    pub addr: SocketAddr,
    pub connection: Arc<ConnectionSlot>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_count_as_ipv4_or_ipv6_slash_64() {
        let v4: IpAddr = "192.0.2.7".parse().unwrap();
        let mapped: IpAddr = "::ffff:192.0.2.7".parse().unwrap();
        assert_eq!(AddressKey::of(v4), AddressKey::of(mapped));
        assert_eq!(AddressKey::of(v4), AddressKey::V4(0xc000_0207));
        let a: IpAddr = "2001:db8:1:2::1".parse().unwrap();
        let b: IpAddr = "2001:db8:1:2:ffff::9".parse().unwrap();
        let c: IpAddr = "2001:db8:1:3::1".parse().unwrap();
        assert_eq!(AddressKey::of(a), AddressKey::of(b));
        assert_ne!(AddressKey::of(a), AddressKey::of(c));
        assert_eq!(
            AddressKey::of(a),
            AddressKey::V6Prefix(0x2001_0db8_0001_0002)
        );
    }

    #[test]
    fn counts_refuse_at_either_cap_and_recover() {
        let a = Some(AddressKey::V4(1));
        let b = Some(AddressKey::V4(2));
        let mut c = Counts::new(3, 2);
        assert_eq!(c.take(a), Ok(()));
        assert_eq!(c.take(a), Ok(()));
        assert_eq!(c.take(a), Err(Refused::AddressLimit));
        assert_eq!(c.take(b), Ok(()));
        assert_eq!(c.take(b), Err(Refused::Limit));
        assert_eq!(c.take(None), Err(Refused::Limit));
        c.give_back(a);
        assert_eq!(c.total, 2);
        assert_eq!(c.take(b), Ok(()));
        assert_eq!(c.take(a), Err(Refused::Limit));
        for k in [a, b, b] {
            c.give_back(k);
        }
        assert_eq!((c.total, c.per.len()), (0, 0));
    }
}
