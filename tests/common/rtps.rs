//! RTPS datagrams made by hand, as a hostile or faulty peer on the domain sends them (RTPS v2.5
//! section 9.4, little-endian submessages), and a sender that delivers them to every participant of
//! a domain on this host. The hostile-network tests and the RTPS fuzz harness use it; the GUIDs come
//! from a running participant's discovery ([`mavteam_nodes::ros::RosNode::discovered_writer_guids`]).
#![allow(dead_code)]

use std::net::{Ipv4Addr, SocketAddr, UdpSocket};

pub const ACKNACK: u8 = 0x06;
pub const HEARTBEAT: u8 = 0x07;
pub const GAP: u8 = 0x08;
pub const INFO_TS: u8 = 0x09;
pub const INFO_DST: u8 = 0x0e;
pub const NACK_FRAG: u8 = 0x12;
pub const HEARTBEAT_FRAG: u8 = 0x13;
pub const DATA: u8 = 0x15;
pub const DATA_FRAG: u8 = 0x16;

/// The little-endian flag every submessage here carries.
const E: u8 = 0x01;
/// ENTITYID_UNKNOWN: the submessage is for every reader of the writer.
pub const ANY_READER: [u8; 4] = [0; 4];

/// A writer's GUID split as RTPS sends it.
#[derive(Clone, Copy, Debug)]
pub struct Guid {
    pub prefix: [u8; 12],
    pub entity: [u8; 4],
}

impl Guid {
    pub fn of(bytes: [u8; 16]) -> Self {
        let mut prefix = [0; 12];
        prefix.copy_from_slice(&bytes[..12]);
        let mut entity = [0; 4];
        entity.copy_from_slice(&bytes[12..]);
        Guid { prefix, entity }
    }
}

/// An RTPS sequence number on the wire: high i32, then low u32.
fn sn(v: i64) -> [u8; 8] {
    let mut b = [0; 8];
    b[..4].copy_from_slice(&((v >> 32) as i32).to_le_bytes());
    b[4..].copy_from_slice(&(v as u32).to_le_bytes());
    b
}

/// One RTPS message: the header in the name of a GUID prefix, then submessages.
#[derive(Clone, Debug)]
pub struct Message {
    pub bytes: Vec<u8>,
}

impl Message {
    pub fn new(prefix: [u8; 12]) -> Self {
        let mut bytes = b"RTPS".to_vec();
        bytes.extend_from_slice(&[2, 4, 0x01, 0x0f]); // version 2.4, vendor RustDDS
        bytes.extend_from_slice(&prefix);
        Message { bytes }
    }

    /// A submessage with a body of its own making (octetsToNextHeader from the body's length).
    pub fn raw(mut self, id: u8, flags: u8, body: &[u8]) -> Self {
        self.bytes.push(id);
        self.bytes.push(flags);
        self.bytes.extend_from_slice(&(body.len() as u16).to_le_bytes());
        self.bytes.extend_from_slice(body);
        self
    }

    pub fn info_dst(self, prefix: [u8; 12]) -> Self {
        self.raw(INFO_DST, E, &prefix)
    }

    pub fn info_ts(self, seconds: i32, fraction: u32) -> Self {
        let mut b = seconds.to_le_bytes().to_vec();
        b.extend_from_slice(&fraction.to_le_bytes());
        self.raw(INFO_TS, E, &b)
    }

    pub fn data(self, reader: [u8; 4], writer: [u8; 4], seq: i64, payload: &[u8]) -> Self {
        let mut b = vec![0, 0, 16, 0]; // extraFlags, octetsToInlineQos
        b.extend_from_slice(&reader);
        b.extend_from_slice(&writer);
        b.extend_from_slice(&sn(seq));
        b.extend_from_slice(payload);
        self.raw(DATA, E | 0x04, &b) // D: a serialized sample follows
    }

    #[allow(clippy::too_many_arguments)]
    pub fn data_frag(self, reader: [u8; 4], writer: [u8; 4], seq: i64, start: u32, count: u16, fragment_size: u16, sample_size: u32, payload: &[u8]) -> Self {
        let mut b = vec![0, 0, 28, 0];
        b.extend_from_slice(&reader);
        b.extend_from_slice(&writer);
        b.extend_from_slice(&sn(seq));
        b.extend_from_slice(&start.to_le_bytes());
        b.extend_from_slice(&count.to_le_bytes());
        b.extend_from_slice(&fragment_size.to_le_bytes());
        b.extend_from_slice(&sample_size.to_le_bytes());
        b.extend_from_slice(payload);
        self.raw(DATA_FRAG, E, &b)
    }

    pub fn heartbeat(self, reader: [u8; 4], writer: [u8; 4], first: i64, last: i64, count: i32, final_flag: bool) -> Self {
        let mut b = reader.to_vec();
        b.extend_from_slice(&writer);
        b.extend_from_slice(&sn(first));
        b.extend_from_slice(&sn(last));
        b.extend_from_slice(&count.to_le_bytes());
        self.raw(HEARTBEAT, E | if final_flag { 0x02 } else { 0 }, &b)
    }

    pub fn heartbeat_frag(self, reader: [u8; 4], writer: [u8; 4], seq: i64, last_fragment: u32, count: i32) -> Self {
        let mut b = reader.to_vec();
        b.extend_from_slice(&writer);
        b.extend_from_slice(&sn(seq));
        b.extend_from_slice(&last_fragment.to_le_bytes());
        b.extend_from_slice(&count.to_le_bytes());
        self.raw(HEARTBEAT_FRAG, E, &b)
    }

    /// A set on the wire: base, bit count, then the bitmap's words.
    fn set(b: &mut Vec<u8>, base: &[u8], num_bits: u32, words: &[u32]) {
        b.extend_from_slice(base);
        b.extend_from_slice(&num_bits.to_le_bytes());
        for w in words {
            b.extend_from_slice(&w.to_le_bytes());
        }
    }

    pub fn gap(self, reader: [u8; 4], writer: [u8; 4], start: i64, base: i64, num_bits: u32, words: &[u32]) -> Self {
        let mut b = reader.to_vec();
        b.extend_from_slice(&writer);
        b.extend_from_slice(&sn(start));
        Self::set(&mut b, &sn(base), num_bits, words);
        self.raw(GAP, E, &b)
    }

    pub fn acknack(self, reader: [u8; 4], writer: [u8; 4], base: i64, num_bits: u32, words: &[u32], count: i32) -> Self {
        let mut b = reader.to_vec();
        b.extend_from_slice(&writer);
        Self::set(&mut b, &sn(base), num_bits, words);
        b.extend_from_slice(&count.to_le_bytes());
        self.raw(ACKNACK, E, &b)
    }

    #[allow(clippy::too_many_arguments)]
    pub fn nack_frag(self, reader: [u8; 4], writer: [u8; 4], seq: i64, base: u32, num_bits: u32, words: &[u32], count: i32) -> Self {
        let mut b = reader.to_vec();
        b.extend_from_slice(&writer);
        b.extend_from_slice(&sn(seq));
        Self::set(&mut b, &base.to_le_bytes(), num_bits, words);
        b.extend_from_slice(&count.to_le_bytes());
        self.raw(NACK_FRAG, E, &b)
    }
}

/// Sends datagrams to every participant of one domain on this host: the domain's user-traffic
/// multicast group and the user-traffic unicast port of each participant slot (RTPS v2.5 9.6.1.1
/// port numbers). Only loopback exists in the test namespace, so nothing leaves it.
pub struct Sender {
    socket: UdpSocket,
    targets: Vec<SocketAddr>,
}

impl Sender {
    /// Participant slots probed by unicast; the tests run far fewer participants per domain.
    const SLOTS: u16 = 48;

    pub fn for_domain(domain: u16) -> Self {
        let base = 7400 + 250 * domain;
        let mut targets = vec![SocketAddr::from((Ipv4Addr::new(239, 255, 0, 1), base + 1))];
        targets.extend((0..Self::SLOTS).map(|k| SocketAddr::from((Ipv4Addr::LOCALHOST, base + 11 + 2 * k))));
        let sender = Sender::to(targets);
        sender.socket.set_multicast_loop_v4(true).unwrap();
        sender
    }

    /// Every target gets the message (a port nobody listens on refuses it; that is not an error).
    pub fn send(&self, message: &Message) {
        for t in &self.targets {
            let _ = self.socket.send_to(&message.bytes, t);
        }
    }
}

/// The builtin (discovery) endpoints of every participant (RTPS v2.5 9.3.1.4): SPDP, SEDP
/// publications and subscriptions, topics, participant messages; writers end 0xc2, readers 0xc7.
pub const BUILTIN_WRITERS: [[u8; 4]; 5] = [[0, 1, 0, 0xc2], [0, 0, 3, 0xc2], [0, 0, 4, 0xc2], [0, 0, 2, 0xc2], [0, 2, 0, 0xc2]];
pub const BUILTIN_READERS: [[u8; 4]; 5] = [[0, 1, 0, 0xc7], [0, 0, 3, 0xc7], [0, 0, 4, 0xc7], [0, 0, 2, 0xc7], [0, 2, 0, 0xc7]];

/// A seeded structure-aware generator of RTPS datagrams for the fuzz harness: each message is a
/// header in a real participant's name (mostly) and one to four submessages of the kinds the
/// receive path handles, in the names of real writers and readers, with fields drawn from the
/// values where bugs live (0, 1, the ends of every integer, bitmap widths around 32 and 256,
/// fragment sizes around the sample bound, sequence numbers just ahead and absurdly ahead); then,
/// sometimes, a byte-level mutation (flips, a cut, a wrong submessage length, the endianness flag).
/// The same seed gives the same datagrams.
pub struct Fuzz {
    state: u64,
    writers: Vec<Guid>,
    readers: Vec<Guid>,
    prefixes: Vec<[u8; 12]>,
}

impl Fuzz {
    pub fn new(seed: u64, writers: Vec<Guid>, readers: Vec<Guid>) -> Self {
        let mut prefixes: Vec<[u8; 12]> = writers.iter().chain(&readers).map(|g| g.prefix).collect();
        prefixes.sort();
        prefixes.dedup();
        assert!(!writers.is_empty() && !readers.is_empty(), "the fuzz harness needs real writers and readers");
        Fuzz { state: seed ^ 0x9e37_79b9_7f4a_7c15, writers, readers, prefixes }
    }

    /// SplitMix64: small, and the same on every platform.
    fn u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.u64() % n as u64) as usize
    }

    fn chance(&mut self, percent: u64) -> bool {
        self.u64() % 100 < percent
    }

    fn pick<T: Copy>(&mut self, from: &[T]) -> T {
        from[self.below(from.len())]
    }

    fn bytes(&mut self, max: usize) -> Vec<u8> {
        let n = self.below(max + 1);
        (0..n).map(|_| self.u64() as u8).collect()
    }

    fn seq(&mut self) -> i64 {
        let v = self.u64() as i64;
        self.pick(&[0, 1, 2, 3, -1, i64::MIN, i64::MAX, 1 << 31, 1 << 32, (1 << 32) - 1, 1 << 62, v, v & 0xffff, 1 + (v & 0x3ff), 1 << 40])
    }

    fn u32(&mut self) -> u32 {
        let v = self.u64() as u32;
        self.pick(&[0, 1, 2, 31, 32, 33, 255, 256, 257, 1023, 1024, u32::MAX, u32::MAX - 1, 1 << 20, (1 << 20) + 1, v, v & 0xffff])
    }

    fn i32(&mut self) -> i32 {
        let v = self.u64() as i32;
        self.pick(&[0, 1, -1, i32::MIN, i32::MAX, v, v & 0xff])
    }

    fn words(&mut self) -> Vec<u32> {
        let n = self.pick(&[0, 1, 2, 7, 8, 9]);
        (0..n).map(|_| self.u32()).collect()
    }

    fn writer(&mut self) -> [u8; 4] {
        match self.below(10) {
            0..=6 => {
                let k = self.below(self.writers.len());
                self.writers[k].entity
            }
            7 | 8 => self.pick(&BUILTIN_WRITERS),
            _ => (self.u64() as u32).to_le_bytes(),
        }
    }

    fn reader(&mut self) -> [u8; 4] {
        match self.below(10) {
            0..=4 => ANY_READER,
            5..=7 => {
                let k = self.below(self.readers.len());
                self.readers[k].entity
            }
            8 => self.pick(&BUILTIN_READERS),
            _ => (self.u64() as u32).to_le_bytes(),
        }
    }

    fn prefix(&mut self) -> [u8; 12] {
        if self.chance(90) {
            {
                let k = self.below(self.prefixes.len());
                self.prefixes[k]
            }
        } else {
            let mut p = [0; 12];
            p.iter_mut().for_each(|b| *b = self.u64() as u8);
            p
        }
    }

    /// A payload: an encapsulation header (CDR little- or big-endian, PL_CDR, or junk) and bytes.
    fn payload(&mut self) -> Vec<u8> {
        let mut p = match self.below(4) {
            0 => vec![0, 1, 0, 0],
            1 => vec![0, 0, 0, 0],
            2 => vec![0, 3, 0, 0],
            _ => vec![],
        };
        p.extend(self.bytes(300));
        p
    }

    fn submessage(&mut self, m: Message) -> Message {
        let (r, w) = (self.reader(), self.writer());
        match self.below(11) {
            0 => {
                let payload = self.payload();
                let seq = self.seq();
                m.data(r, w, seq, &payload)
            }
            1 | 2 => {
                let (seq, start, sample) = (self.seq(), self.u32(), self.u32());
                let count = self.pick(&[0, 1, 2, u16::MAX]);
                let fragment_size = self.pick(&[0, 1, 8, 1024, 1344, u16::MAX]);
                let payload = self.bytes(1400);
                m.data_frag(r, w, seq, start, count, fragment_size, sample, &payload)
            }
            3 | 4 => {
                let (first, last, count) = (self.seq(), self.seq(), self.i32());
                let final_flag = self.chance(50);
                m.heartbeat(r, w, first, last, count, final_flag)
            }
            5 => {
                let (seq, last, count) = (self.seq(), self.u32(), self.i32());
                m.heartbeat_frag(r, w, seq, last, count)
            }
            6 => {
                let (start, base, bits, words) = (self.seq(), self.seq(), self.u32(), self.words());
                m.gap(r, w, start, base, bits, &words)
            }
            7 => {
                // An ACKNACK comes from a reader to a writer: the entity ids the other way round.
                let reader = {
                    let k = self.below(self.readers.len());
                    self.readers[k].entity
                };
                let (base, bits, words, count) = (self.seq(), self.u32(), self.words(), self.i32());
                m.acknack(reader, w, base, bits, &words, count)
            }
            8 => {
                let reader = {
                    let k = self.below(self.readers.len());
                    self.readers[k].entity
                };
                let (seq, base, bits, words, count) = (self.seq(), self.u32(), self.u32(), self.words(), self.i32());
                m.nack_frag(reader, w, seq, base, bits, &words, count)
            }
            9 => {
                if self.chance(50) {
                    let p = self.prefix();
                    m.info_dst(p)
                } else {
                    let (s, f) = (self.i32(), self.u32());
                    m.info_ts(s, f)
                }
            }
            _ => {
                // Any submessage id, flags and body: INFO_SRC, INFO_REPLY, PAD, vendor ones, junk.
                let (id, flags, body) = (self.u64() as u8, self.u64() as u8, self.bytes(64));
                m.raw(id, flags, &body)
            }
        }
    }

    /// The next datagram.
    pub fn next_message(&mut self) -> Message {
        let prefix = self.prefix();
        let mut m = Message::new(prefix);
        for _ in 0..1 + self.below(4) {
            m = self.submessage(m);
        }
        if self.chance(15) {
            let n = m.bytes.len();
            match self.below(4) {
                0 => {
                    for _ in 0..1 + self.below(4) {
                        let i = self.below(n);
                        m.bytes[i] ^= 1 << self.below(8);
                    }
                }
                1 => m.bytes.truncate(self.below(n)),
                // The first submessage's octetsToNextHeader.
                2 => {
                    let v = self.pick(&[0u16, 1, 3, 4, u16::MAX]).to_le_bytes();
                    m.bytes[22..24].copy_from_slice(&v);
                }
                // Its endianness flag: the same bytes read big-endian.
                _ => m.bytes[21] ^= 0x01,
            }
        }
        m
    }
}

/// Where the fuzz harness sends: every UDP port of this network namespace in `domain`'s range
/// (RTPS v2.5 9.6.1.1: multicast and unicast, metatraffic and user traffic) that the calling
/// process has not bound itself, from `/proc/net/udp`, so the test's own participant is spared.
pub fn node_ports(domain: u16) -> Vec<SocketAddr> {
    let base = 7400 + 250 * domain as u32;
    let own: std::collections::HashSet<String> = std::fs::read_dir("/proc/self/fd")
        .unwrap()
        .filter_map(|e| std::fs::read_link(e.ok()?.path()).ok())
        .filter_map(|l| l.to_str()?.strip_prefix("socket:[")?.strip_suffix(']').map(String::from))
        .collect();
    let table = std::fs::read_to_string("/proc/net/udp").unwrap();
    // (port, inode) of every socket in the domain's range.
    let sockets: Vec<(u32, String)> = table
        .lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            let port = u32::from_str_radix(f.get(1)?.rsplit(':').next()?, 16).ok()?;
            (base..base + 250).contains(&port).then(|| (port, f.get(9).unwrap_or(&"").to_string()))
        })
        .collect();
    // A port this process shares (the multicast ones) could hand a datagram to the test's own
    // participant, so it is left out too.
    let ours: std::collections::HashSet<u32> = sockets.iter().filter(|(_, i)| own.contains(i)).map(|(p, _)| *p).collect();
    let mut ports: Vec<u32> = sockets.into_iter().map(|(p, _)| p).filter(|p| !ours.contains(p)).collect();
    ports.sort();
    ports.dedup();
    ports.into_iter().map(|p| SocketAddr::from((Ipv4Addr::LOCALHOST, p as u16))).collect()
}

/// The namespace's count of datagrams the kernel dropped for a full receive buffer
/// (`/proc/net/snmp`, Udp RcvbufErrors): a datagram dropped there never reached a node.
pub fn udp_receive_buffer_drops() -> u64 {
    let snmp = std::fs::read_to_string("/proc/net/snmp").unwrap();
    let mut udp = snmp.lines().filter(|l| l.starts_with("Udp:"));
    let (names, values) = (udp.next().unwrap(), udp.next().unwrap());
    let k = names.split_whitespace().position(|n| n == "RcvbufErrors").expect("Udp RcvbufErrors in /proc/net/snmp");
    values.split_whitespace().nth(k).unwrap().parse().unwrap()
}

impl Sender {
    /// A sender whose targets are the given ports.
    pub fn to(targets: Vec<SocketAddr>) -> Self {
        super::assert_private_network();
        let socket = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0)).expect("a UDP socket for forged datagrams");
        Sender { socket, targets }
    }

    /// Sends to target `k` (modulo their number) only.
    pub fn send_one(&self, message: &Message, k: usize) {
        let _ = self.socket.send_to(&message.bytes, self.targets[k % self.targets.len()]);
    }

    pub fn targets(&self) -> &[SocketAddr] {
        &self.targets
    }
}
