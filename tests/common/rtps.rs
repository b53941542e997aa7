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
        super::assert_private_network();
        let socket = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0)).expect("a UDP socket for forged datagrams");
        socket.set_multicast_loop_v4(true).unwrap();
        let base = 7400 + 250 * domain;
        let mut targets = vec![SocketAddr::from((Ipv4Addr::new(239, 255, 0, 1), base + 1))];
        targets.extend((0..Self::SLOTS).map(|k| SocketAddr::from((Ipv4Addr::LOCALHOST, base + 11 + 2 * k))));
        Sender { socket, targets }
    }

    /// Every target gets the message (a port nobody listens on refuses it; that is not an error).
    pub fn send(&self, message: &Message) {
        for t in &self.targets {
            let _ = self.socket.send_to(&message.bytes, t);
        }
    }
}
