//! Counting what liblcm cannot: messages lost to missing fragments, and messages missing
//! altogether, per channel.
//!
//! liblcm 1.5.3 reassembles LC03 fragments in its receive thread (`lcm_udpm.c`,
//! `_recv_message_fragment`) and drops an incomplete message with only a debug print
//! (`dbg(DBG_LCM, "Dropping message (missing %d fragments)")`); its packet counters
//! (`udp_rx`, `udp_discarded_bad`) live in the private provider struct and no API returns them.
//! So no counter can be read from liblcm itself.
//!
//! A [`FragmentObserver`] is a passive second socket on the same multicast group and port (both
//! sockets use `SO_REUSEADDR`, as liblcm does, so the kernel hands each datagram to both). It
//! parses only the LC02/LC03 headers (lcm `docs/content/udp-multicast-protocol.md`) and never
//! delivers messages — delivery stays liblcm's. It counts, per channel:
//! - `lost_fragmented`: LC03 messages whose fragments did not all arrive within `timeout` (the
//!   channel is known when fragment 0 arrived; otherwise the loss is counted under `""`);
//! - per sender (address and port, i.e. one publishing `lcm_t`), `sequence_gaps`: message sequence
//!   numbers skipped entirely (liblcm numbers every message an `lcm_t` sends, on any channel).
//!
//! What it sees is what the network delivered to this host's socket layer: a datagram the
//! subscriber's own socket dropped because *its* receive buffer was full is not visible here (the
//! observer has its own buffer). Duplicated fragments are recognised by fragment number and
//! counted once.

use std::collections::HashMap;
use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::os::fd::FromRawFd;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

const MAGIC_SHORT: &[u8; 4] = b"LC02";
const MAGIC_LONG: &[u8; 4] = b"LC03";
/// LC03 header: magic, seqno, message size, fragment offset (u32 each), fragment no, count (u16).
const LONG_HEADER: usize = 20;
/// liblcm's LCM_MAX_MESSAGE_SIZE (1 << 28) over its smallest fragment payload bounds the count.
const MAX_FRAGMENTS: usize = 1 << 16;

/// Counters of a [`FragmentObserver`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ObserverStats {
    /// Datagrams seen (LC02 + LC03, duplicates included).
    pub datagrams: u64,
    /// LC03 messages whose fragments all arrived.
    pub reassembled: u64,
    /// Per channel: fragmented messages that lost a fragment (`""`: fragment 0 was lost too).
    pub lost_fragmented: HashMap<String, u64>,
    /// Sequence numbers skipped by some sender (whole messages that never arrived, any channel).
    pub sequence_gaps: u64,
    /// Datagrams that were not LCM (bad magic, truncated header, absurd sizes).
    pub malformed: u64,
}

impl ObserverStats {
    /// Messages lost to missing fragments, all channels.
    pub fn lost_fragmented_total(&self) -> u64 {
        self.lost_fragmented.values().sum()
    }
}

struct Partial {
    channel: Option<String>,
    seen: Vec<bool>,
    remaining: usize,
    first: Instant,
}

#[derive(Default)]
struct State {
    stats: ObserverStats,
    partial: HashMap<(SocketAddr, u32), Partial>,
    last_seqno: HashMap<SocketAddr, u32>,
}

impl State {
    fn sequence(&mut self, from: SocketAddr, seqno: u32) {
        if let Some(last) = self.last_seqno.get(&from).copied() {
            let d = seqno.wrapping_sub(last);
            // forward by less than half the space: a later message (d − 1 skipped); else late/duplicate
            if d == 0 || d > u32::MAX / 2 {
                return;
            }
            self.stats.sequence_gaps += (d - 1) as u64;
        }
        self.last_seqno.insert(from, seqno);
    }

    fn datagram(&mut self, from: SocketAddr, d: &[u8], now: Instant) {
        self.stats.datagrams += 1;
        if d.len() >= 8 && &d[..4] == MAGIC_SHORT {
            self.sequence(from, u32::from_be_bytes([d[4], d[5], d[6], d[7]]));
            return;
        }
        if d.len() < LONG_HEADER || &d[..4] != MAGIC_LONG {
            self.stats.malformed += 1;
            return;
        }
        let seqno = u32::from_be_bytes([d[4], d[5], d[6], d[7]]);
        let no = u16::from_be_bytes([d[16], d[17]]) as usize;
        let count = u16::from_be_bytes([d[18], d[19]]) as usize;
        if count == 0 || count > MAX_FRAGMENTS || no >= count {
            self.stats.malformed += 1;
            return;
        }
        let key = (from, seqno);
        if !self.partial.contains_key(&key) {
            // a fragment of a message already completed or expired is a late duplicate: ignored
            if self.last_seqno.get(&from).is_some_and(|&l| seqno.wrapping_sub(l) > u32::MAX / 2 || seqno == l) {
                return;
            }
            self.sequence(from, seqno);
            self.partial.insert(key, Partial { channel: None, seen: vec![false; count], remaining: count, first: now });
        }
        let Some(p) = self.partial.get_mut(&key) else { return };
        if no == 0 {
            let rest = &d[LONG_HEADER..];
            let end = rest.iter().position(|&b| b == 0).unwrap_or(rest.len());
            p.channel = Some(String::from_utf8_lossy(&rest[..end]).into_owned());
        }
        if p.seen.len() != count || p.seen[no] {
            return; // duplicate fragment (or an inconsistent count): counted once
        }
        p.seen[no] = true;
        p.remaining -= 1;
        if p.remaining == 0 {
            self.partial.remove(&key);
            self.stats.reassembled += 1;
        }
    }

    /// Partial messages older than `timeout` are lost.
    fn expire(&mut self, now: Instant, timeout: Duration) {
        let lost: Vec<(SocketAddr, u32)> = self.partial.iter().filter(|(_, p)| now.duration_since(p.first) >= timeout).map(|(k, _)| *k).collect();
        for k in lost {
            if let Some(p) = self.partial.remove(&k) {
                *self.stats.lost_fragmented.entry(p.channel.unwrap_or_default()).or_default() += 1;
            }
        }
    }
}

/// See the module documentation. Dropping it stops its thread.
pub struct FragmentObserver {
    state: Arc<Mutex<State>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// Multicast group and port of a `udpm://group:port?…` URL (LCM's default group and port when
/// left out).
pub fn udpm_group(url: &str) -> Option<(Ipv4Addr, u16)> {
    let rest = url.strip_prefix("udpm://")?;
    let addr = rest.split('?').next().unwrap_or("");
    let (host, port) = match addr.split_once(':') {
        Some((h, p)) => (h, p.parse().ok()?),
        None => (addr, 7667),
    };
    let host = if host.is_empty() { "239.255.76.67" } else { host };
    Some((host.parse().ok()?, port))
}

fn reuse_socket(port: u16) -> std::io::Result<UdpSocket> {
    // SAFETY: plain socket(2)/setsockopt(2)/bind(2) on a descriptor this function owns; on error it is closed.
    unsafe {
        let fd = libc::socket(libc::AF_INET, libc::SOCK_DGRAM | libc::SOCK_CLOEXEC, 0);
        if fd < 0 {
            return Err(std::io::Error::last_os_error());
        }
        let sock = UdpSocket::from_raw_fd(fd);
        let one: libc::c_int = 1;
        if libc::setsockopt(fd, libc::SOL_SOCKET, libc::SO_REUSEADDR, &one as *const _ as *const libc::c_void, std::mem::size_of::<libc::c_int>() as libc::socklen_t) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        let addr = libc::sockaddr_in {
            sin_family: libc::AF_INET as libc::sa_family_t,
            sin_port: port.to_be(),
            sin_addr: libc::in_addr { s_addr: 0 },
            sin_zero: [0; 8],
        };
        if libc::bind(fd, &addr as *const _ as *const libc::sockaddr, std::mem::size_of::<libc::sockaddr_in>() as libc::socklen_t) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        Ok(sock)
    }
}

impl FragmentObserver {
    /// Joins the multicast group of `url` (`udpm://…`) on a passive socket and starts counting;
    /// a partial message is lost once `timeout` passed since its first fragment (liblcm keeps
    /// partial messages until its store evicts them; 1 s is a generous bound for loopback and LAN).
    pub fn start(url: &str, timeout: Duration) -> std::io::Result<FragmentObserver> {
        let (group, port) = udpm_group(url).ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, format!("not a udpm:// URL: {url}")))?;
        let sock = reuse_socket(port)?;
        sock.join_multicast_v4(&group, &Ipv4Addr::UNSPECIFIED)?;
        sock.set_read_timeout(Some(Duration::from_millis(20)))?;
        let state = Arc::new(Mutex::new(State::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let (st, sp) = (state.clone(), stop.clone());
        let thread = std::thread::Builder::new().name("tsk-lcm-observer".into()).spawn(move || {
            let mut buf = vec![0u8; 65536];
            while !sp.load(Ordering::Acquire) {
                let got = sock.recv_from(&mut buf);
                let now = Instant::now();
                let mut s = st.lock().unwrap_or_else(|p| p.into_inner());
                if let Ok((n, from)) = got {
                    s.datagram(from, &buf[..n], now);
                }
                s.expire(now, timeout);
            }
        })?;
        Ok(FragmentObserver { state, stop, thread: Some(thread) })
    }

    /// The counters so far.
    pub fn stats(&self) -> ObserverStats {
        self.state.lock().unwrap_or_else(|p| p.into_inner()).stats.clone()
    }
}

impl Drop for FragmentObserver {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lc03(seqno: u32, no: u16, count: u16, channel: &str) -> Vec<u8> {
        let mut d = Vec::new();
        d.extend_from_slice(b"LC03");
        d.extend_from_slice(&seqno.to_be_bytes());
        d.extend_from_slice(&300u32.to_be_bytes());
        d.extend_from_slice(&(no as u32 * 100).to_be_bytes());
        d.extend_from_slice(&no.to_be_bytes());
        d.extend_from_slice(&count.to_be_bytes());
        if no == 0 {
            d.extend_from_slice(channel.as_bytes());
            d.push(0);
        }
        d.extend_from_slice(&[7u8; 100]);
        d
    }

    #[test]
    fn counts_lost_fragments_per_channel_duplicates_once_and_sequence_gaps() {
        let a: SocketAddr = "127.0.0.1:5000".parse().unwrap();
        let b: SocketAddr = "127.0.0.1:5001".parse().unwrap();
        let mut s = State::default();
        let t0 = Instant::now();
        // complete, reordered, with a duplicate
        for (no, t) in [(0, 0), (2, 1), (2, 2), (1, 3)] {
            s.datagram(a, &lc03(10, no, 3, "A"), t0 + Duration::from_millis(t));
        }
        // lost fragment 1 on channel B; lost fragment 0 (channel unknown)
        s.datagram(a, &lc03(11, 0, 3, "B"), t0);
        s.datagram(a, &lc03(11, 2, 3, "B"), t0);
        s.datagram(a, &lc03(12, 1, 2, "C"), t0);
        // LC02 from another sender: 1, 2, then 5 (3 and 4 missing)
        for q in [1u32, 2, 5] {
            let mut d = b"LC02".to_vec();
            d.extend_from_slice(&q.to_be_bytes());
            d.extend_from_slice(b"X\0payload");
            s.datagram(b, &d, t0);
        }
        // sender a jumps from 12 to 15: two messages never seen
        s.datagram(a, &lc03(15, 0, 1, "A"), t0);
        s.datagram(a, b"junk", t0);
        s.expire(t0 + Duration::from_millis(10), Duration::from_millis(500));
        assert_eq!(s.stats.lost_fragmented_total(), 0, "not yet expired");
        s.expire(t0 + Duration::from_secs(1), Duration::from_millis(500));
        let st = &s.stats;
        assert_eq!(st.reassembled, 2);
        assert_eq!(st.lost_fragmented.get("B"), Some(&1));
        assert_eq!(st.lost_fragmented.get(""), Some(&1));
        assert_eq!(st.lost_fragmented_total(), 2);
        assert_eq!(st.sequence_gaps, 2 + 2);
        assert_eq!(st.malformed, 1);
        assert_eq!(st.datagrams, 4 + 3 + 3 + 1 + 1);
        // a late fragment of an expired message does not resurrect it
        s.datagram(a, &lc03(11, 1, 3, "B"), t0 + Duration::from_secs(2));
        s.expire(t0 + Duration::from_secs(5), Duration::from_millis(500));
        assert_eq!(s.stats.lost_fragmented_total(), 2);
    }

    #[test]
    fn urls() {
        assert_eq!(udpm_group("udpm://239.255.76.67:7667?ttl=0"), Some((Ipv4Addr::new(239, 255, 76, 67), 7667)));
        assert_eq!(udpm_group("udpm://239.1.2.3:9000"), Some((Ipv4Addr::new(239, 1, 2, 3), 9000)));
        assert_eq!(udpm_group("udpm://"), Some((Ipv4Addr::new(239, 255, 76, 67), 7667)));
        assert_eq!(udpm_group("file:///x.lcmlog"), None);
    }
}
