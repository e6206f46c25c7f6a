//! The wire format of the loop split at UDP (docs/hil.md has the byte table): little-endian
//! throughout; a 24-byte header, then the fields as f64.
//!
//! ```text
//! offset  size  type  field
//!      0     4  u8    magic "AMFC" (0x41 0x4d 0x46 0x43)
//!      4     2  u16   version = 1
//!      6     2  u16   kind: 1 measurement, 2 command, 3 hello
//!      8     8  u64   sequence number
//!     16     8  f64   time t_s (s)
//!     24     -  f64   the fields of the kind:
//!                     measurement (64 bytes): r_m_per_s, v_meas_m_per_s, a_meas_m_per_s2,
//!                                             p_l_pa, watchdog (0 or 1)
//!                     command (32 bytes):     i_ma
//!                     hello (24 bytes):       none
//! ```
//!
//! With [`Framing::Raw`] the header is dropped: a measurement is its 5 doubles (40 bytes), a
//! command its one (8 bytes), a hello an empty datagram; the size is then the kind, and the
//! sequence numbers are counted locally. Doubles travel as their exact bits, so a value sent is
//! the value received. A datagram that is not one of these ([`Malformed`]: its size, magic,
//! version or kind, a non-finite command or measured velocity) is never applied.

use serde::Serialize;

/// The first four bytes of every datagram with a header.
pub const MAGIC: [u8; 4] = *b"AMFC";
/// The version this build speaks.
pub const VERSION: u16 = 1;
/// Bytes of the header.
pub const HEADER_BYTES: usize = 24;
/// Doubles of a measurement: r, v_meas, a_meas, p_l, watchdog.
pub const MEASUREMENT_FIELDS: usize = 5;
/// The largest datagram of the format (a measurement with its header, 64 bytes).
pub const MAX_BYTES: usize = HEADER_BYTES + 8 * MEASUREMENT_FIELDS;
/// The receive buffer: larger than any valid datagram, so that an oversized one is seen whole
/// enough to be counted as the wrong size rather than cut to a valid one.
pub const RECEIVE_BYTES: usize = 2048;

/// Whether datagrams carry the header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Framing {
    /// The 24-byte header, then the fields.
    Header,
    /// The fields alone (`--raw`), for tools whose UDP blocks send bare doubles.
    Raw,
}

/// What a datagram is (the header's `kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// The plant's end to the controller's: what the sensors read.
    Measurement = 1,
    /// The controller's end to the plant's: the valve current.
    Command = 2,
    /// The controller's end announcing itself (and asking for the current measurement).
    Hello = 3,
}

impl Kind {
    /// The datagram's size with `framing` (bytes).
    pub fn size(self, framing: Framing) -> usize {
        let fields = match self {
            Kind::Measurement => MEASUREMENT_FIELDS,
            Kind::Command => 1,
            Kind::Hello => 0,
        };
        let header = match framing {
            Framing::Header => HEADER_BYTES,
            Framing::Raw => 0,
        };
        header + 8 * fields
    }
}

/// A measurement's fields: what the sensing end read at a controller instant, and the plant's
/// watchdog.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// The command r (m/s) at the plant's end.
    pub r_m_per_s: f64,
    /// The measured velocity v_meas (m/s).
    pub v_meas_m_per_s: f64,
    /// The measured acceleration a_meas (m/s^2); NaN when the controller's end makes it.
    pub a_meas_m_per_s2: f64,
    /// The load pressure P_l (Pa).
    pub p_l_pa: f64,
    /// True while the plant's watchdog holds the valve at 0 mA.
    pub watchdog: bool,
}

/// A datagram of the format, decoded. Sequence numbers and times are None with
/// [`Framing::Raw`], which carries neither.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Datagram {
    /// A measurement.
    Measurement {
        /// Its sequence number k (the controller instant's index).
        seq: Option<u64>,
        /// t_k (s).
        t_s: Option<f64>,
        /// Its fields.
        reading: Reading,
    },
    /// A command: the current for the measurement of the same sequence number.
    Command {
        /// The sequence number of the measurement it answers.
        seq: Option<u64>,
        /// The valve current (mA), finite.
        i_ma: f64,
    },
    /// A hello.
    Hello,
}

/// Why a datagram was not one of the format's: each is counted ([`MalformedCounts`]) and the
/// datagram ignored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Malformed {
    /// Not the size of any kind this end takes (bytes received).
    Size(usize),
    /// The first four bytes are not `AMFC`.
    Magic,
    /// Another version of the format.
    Version(u16),
    /// A kind this end does not take.
    Kind(u16),
    /// A command that is not finite, or a measured velocity that is not.
    NonFinite,
}

/// The malformed datagrams received, by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct MalformedCounts {
    /// All of them.
    pub total: u64,
    /// Of a size no kind has.
    pub size: u64,
    /// Without the magic `AMFC`.
    pub magic: u64,
    /// Of another version.
    pub version: u64,
    /// Of a kind this end does not take.
    pub kind: u64,
    /// With a non-finite command or measured velocity.
    pub non_finite: u64,
}

impl MalformedCounts {
    /// Counts one.
    pub fn count(&mut self, why: Malformed) {
        self.total += 1;
        match why {
            Malformed::Size(_) => self.size += 1,
            Malformed::Magic => self.magic += 1,
            Malformed::Version(_) => self.version += 1,
            Malformed::Kind(_) => self.kind += 1,
            Malformed::NonFinite => self.non_finite += 1,
        }
    }
}

/// Writes the header of `kind` into `buf`.
fn put_header(buf: &mut [u8; MAX_BYTES], kind: Kind, seq: u64, t_s: f64) {
    buf[0..4].copy_from_slice(&MAGIC);
    buf[4..6].copy_from_slice(&VERSION.to_le_bytes());
    buf[6..8].copy_from_slice(&(kind as u16).to_le_bytes());
    buf[8..16].copy_from_slice(&seq.to_le_bytes());
    buf[16..24].copy_from_slice(&t_s.to_le_bytes());
}

/// Writes `fields` from byte `at` on.
fn put_fields(buf: &mut [u8; MAX_BYTES], at: usize, fields: &[f64]) {
    for (i, x) in fields.iter().enumerate() {
        buf[at + 8 * i..at + 8 * i + 8].copy_from_slice(&x.to_le_bytes());
    }
}

/// Encodes a datagram of `kind` with `fields` into `buf`; returns its bytes.
fn encode<'b>(
    buf: &'b mut [u8; MAX_BYTES],
    framing: Framing,
    kind: Kind,
    seq: u64,
    t_s: f64,
    fields: &[f64],
) -> &'b [u8] {
    let at = match framing {
        Framing::Header => {
            put_header(buf, kind, seq, t_s);
            HEADER_BYTES
        }
        Framing::Raw => 0,
    };
    put_fields(buf, at, fields);
    &buf[..kind.size(framing)]
}

/// Measurement `seq` at `t_s` with `reading`, into `buf`.
pub fn measurement<'b>(
    buf: &'b mut [u8; MAX_BYTES],
    framing: Framing,
    seq: u64,
    t_s: f64,
    reading: &Reading,
) -> &'b [u8] {
    let fields = [
        reading.r_m_per_s,
        reading.v_meas_m_per_s,
        reading.a_meas_m_per_s2,
        reading.p_l_pa,
        if reading.watchdog { 1.0 } else { 0.0 },
    ];
    encode(buf, framing, Kind::Measurement, seq, t_s, &fields)
}

/// The command `i_ma` for measurement `seq` (at `t_s`), into `buf`.
pub fn command(
    buf: &mut [u8; MAX_BYTES],
    framing: Framing,
    seq: u64,
    t_s: f64,
    i_ma: f64,
) -> &[u8] {
    encode(buf, framing, Kind::Command, seq, t_s, &[i_ma])
}

/// A hello, into `buf`.
pub fn hello(buf: &mut [u8; MAX_BYTES], framing: Framing) -> &[u8] {
    encode(buf, framing, Kind::Hello, 0, 0.0, &[])
}

/// The f64 at byte `at` of `bytes` (which has it).
fn f64_at(bytes: &[u8], at: usize) -> f64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&bytes[at..at + 8]);
    f64::from_le_bytes(b)
}

/// Decodes `bytes` as one of `takes` (the kinds this end receives), or says why it is not.
pub fn decode(bytes: &[u8], framing: Framing, takes: &[Kind]) -> Result<Datagram, Malformed> {
    let (kind, seq, t_s, at) = match framing {
        Framing::Raw => {
            let kind = takes
                .iter()
                .copied()
                .find(|k| k.size(Framing::Raw) == bytes.len())
                .ok_or(Malformed::Size(bytes.len()))?;
            (kind, None, None, 0)
        }
        Framing::Header => {
            if bytes.len() < HEADER_BYTES {
                return Err(Malformed::Size(bytes.len()));
            }
            if bytes[0..4] != MAGIC {
                return Err(Malformed::Magic);
            }
            let version = u16::from_le_bytes([bytes[4], bytes[5]]);
            if version != VERSION {
                return Err(Malformed::Version(version));
            }
            let code = u16::from_le_bytes([bytes[6], bytes[7]]);
            let kind = takes
                .iter()
                .copied()
                .find(|k| *k as u16 == code)
                .ok_or(Malformed::Kind(code))?;
            if bytes.len() != kind.size(Framing::Header) {
                return Err(Malformed::Size(bytes.len()));
            }
            let mut seq = [0u8; 8];
            seq.copy_from_slice(&bytes[8..16]);
            (
                kind,
                Some(u64::from_le_bytes(seq)),
                Some(f64_at(bytes, 16)),
                HEADER_BYTES,
            )
        }
    };
    match kind {
        Kind::Hello => Ok(Datagram::Hello),
        Kind::Command => {
            let i_ma = f64_at(bytes, at);
            if !i_ma.is_finite() {
                return Err(Malformed::NonFinite);
            }
            Ok(Datagram::Command { seq, i_ma })
        }
        Kind::Measurement => {
            let field = |i: usize| f64_at(bytes, at + 8 * i);
            let reading = Reading {
                r_m_per_s: field(0),
                v_meas_m_per_s: field(1),
                a_meas_m_per_s2: field(2),
                p_l_pa: field(3),
                // Anything but 0 is a watchdog that holds the valve.
                watchdog: field(4) != 0.0,
            };
            if !reading.v_meas_m_per_s.is_finite() {
                return Err(Malformed::NonFinite);
            }
            Ok(Datagram::Measurement { seq, t_s, reading })
        }
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // bits that crossed are compared exactly
mod tests {
    use super::*;

    const PLANT_TAKES: [Kind; 2] = [Kind::Command, Kind::Hello];
    const CONTROLLER_TAKES: [Kind; 1] = [Kind::Measurement];

    /// Hex of `bytes`, two digits a byte.
    fn hex(bytes: &[u8]) -> String {
        bytes.iter().map(|b| format!("{b:02x}")).collect()
    }

    #[test]
    fn a_command_is_the_bytes_of_the_table() {
        // Written out from docs/hil.md's table, independently of the encoder: 'AMFC', version
        // 1, kind 2, seq 7, t = 3.5e-4 s, i = 5.25 mA.
        let mut expect = Vec::new();
        expect.extend_from_slice(b"AMFC");
        expect.extend_from_slice(&[1, 0, 2, 0]);
        expect.extend_from_slice(&[7, 0, 0, 0, 0, 0, 0, 0]);
        expect.extend_from_slice(&0x3F36_F006_8DB8_BAC7u64.to_le_bytes()); // 3.5e-4
        expect.extend_from_slice(&0x4015_0000_0000_0000u64.to_le_bytes()); // 5.25
        assert_eq!(3.5e-4f64.to_bits(), 0x3F36_F006_8DB8_BAC7);
        let mut buf = [0u8; MAX_BYTES];
        let got = command(&mut buf, Framing::Header, 7, 3.5e-4, 5.25);
        assert_eq!(hex(got), hex(&expect));
        assert_eq!(got.len(), 32);
        assert_eq!(
            hex(got),
            "414d4643010002000700000000000000c7bab88d06f0363f0000000000001540"
        );
    }

    #[test]
    fn a_measurement_and_a_hello_have_their_sizes_and_fields() {
        let mut buf = [0u8; MAX_BYTES];
        let reading = Reading {
            r_m_per_s: 0.015,
            v_meas_m_per_s: -1e-3,
            a_meas_m_per_s2: f64::NAN,
            p_l_pa: 2.5e6,
            watchdog: true,
        };
        let bytes = measurement(&mut buf, Framing::Header, u64::MAX, 0.2, &reading).to_vec();
        assert_eq!(bytes.len(), 64);
        assert_eq!(&bytes[0..8], &[b'A', b'M', b'F', b'C', 1, 0, 1, 0]);
        assert_eq!(&bytes[8..16], &[0xff; 8]);
        for (i, x) in [0.2f64, 0.015, -1e-3].iter().enumerate() {
            assert_eq!(bytes[16 + 8 * i..24 + 8 * i], x.to_le_bytes());
        }
        assert_eq!(bytes[56..64], 1.0f64.to_le_bytes());
        match decode(&bytes, Framing::Header, &CONTROLLER_TAKES).unwrap() {
            Datagram::Measurement {
                seq,
                t_s,
                reading: r,
            } => {
                assert_eq!((seq, t_s), (Some(u64::MAX), Some(0.2)));
                assert_eq!(r.v_meas_m_per_s.to_bits(), reading.v_meas_m_per_s.to_bits());
                // A NaN acceleration crosses as NaN: the controller's end makes it.
                assert!(r.a_meas_m_per_s2.is_nan());
                assert!(r.watchdog);
            }
            other => panic!("{other:?}"),
        }
        let h = hello(&mut buf, Framing::Header).to_vec();
        assert_eq!(h.len(), 24);
        assert_eq!(&h[0..8], &[b'A', b'M', b'F', b'C', 1, 0, 3, 0]);
        assert_eq!(
            decode(&h, Framing::Header, &PLANT_TAKES),
            Ok(Datagram::Hello)
        );
        assert_eq!(hello(&mut buf, Framing::Raw).len(), 0);
    }

    #[test]
    fn every_bit_pattern_crosses_unchanged() {
        let mut buf = [0u8; MAX_BYTES];
        for bits in [
            0u64,
            1,
            0x8000_0000_0000_0000,
            0x7FEF_FFFF_FFFF_FFFF,
            0x3F50_624D_D2F1_A9FC,
            0xBFF0_0000_0000_0001,
        ] {
            let x = f64::from_bits(bits);
            for framing in [Framing::Header, Framing::Raw] {
                let bytes = command(&mut buf, framing, 3, x, x).to_vec();
                match decode(&bytes, framing, &PLANT_TAKES).unwrap() {
                    Datagram::Command { i_ma, .. } => assert_eq!(i_ma.to_bits(), bits),
                    other => panic!("{other:?}"),
                }
            }
        }
    }

    #[test]
    fn malformed_datagrams_say_why() {
        let mut buf = [0u8; MAX_BYTES];
        let good = command(&mut buf, Framing::Header, 1, 0.0, 1.0).to_vec();
        let with = |f: &dyn Fn(&mut Vec<u8>)| {
            let mut b = good.clone();
            f(&mut b);
            decode(&b, Framing::Header, &PLANT_TAKES)
        };
        assert_eq!(with(&|b| b.truncate(23)), Err(Malformed::Size(23)));
        assert_eq!(with(&|b| b.truncate(31)), Err(Malformed::Size(31)));
        assert_eq!(with(&|b| b.push(0)), Err(Malformed::Size(33)));
        assert_eq!(with(&|b| b[0] = b'a'), Err(Malformed::Magic));
        assert_eq!(with(&|b| b[4] = 2), Err(Malformed::Version(2)));
        assert_eq!(with(&|b| b[6] = 1), Err(Malformed::Kind(1)));
        assert_eq!(with(&|b| b[7] = 1), Err(Malformed::Kind(258)));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(
                with(&|b| b[24..32].copy_from_slice(&bad.to_le_bytes())),
                Err(Malformed::NonFinite)
            );
        }
        // A measurement is the wrong kind for the plant's end, a command for the controller's.
        let m = measurement(
            &mut buf,
            Framing::Header,
            0,
            0.0,
            &Reading {
                r_m_per_s: 0.0,
                v_meas_m_per_s: 0.0,
                a_meas_m_per_s2: 0.0,
                p_l_pa: 0.0,
                watchdog: false,
            },
        )
        .to_vec();
        assert_eq!(
            decode(&m, Framing::Header, &PLANT_TAKES),
            Err(Malformed::Kind(1))
        );
        assert_eq!(
            decode(&good, Framing::Header, &CONTROLLER_TAKES),
            Err(Malformed::Kind(2))
        );
        // Raw: the size is the kind.
        assert_eq!(
            decode(&good[24..], Framing::Raw, &PLANT_TAKES),
            Ok(Datagram::Command {
                seq: None,
                i_ma: 1.0
            })
        );
        assert_eq!(decode(&[], Framing::Raw, &PLANT_TAKES), Ok(Datagram::Hello));
        assert_eq!(
            decode(&good, Framing::Raw, &PLANT_TAKES),
            Err(Malformed::Size(32))
        );
        assert_eq!(
            decode(&m[24..], Framing::Raw, &CONTROLLER_TAKES).map(|_| ()),
            Ok(())
        );
        let mut nan_v = m.clone();
        nan_v[32..40].copy_from_slice(&f64::NAN.to_le_bytes());
        assert_eq!(
            decode(&nan_v, Framing::Header, &CONTROLLER_TAKES),
            Err(Malformed::NonFinite)
        );
        let mut counts = MalformedCounts::default();
        for why in [
            Malformed::Size(3),
            Malformed::Magic,
            Malformed::Version(9),
            Malformed::Kind(4),
            Malformed::NonFinite,
            Malformed::NonFinite,
        ] {
            counts.count(why);
        }
        assert_eq!(
            counts,
            MalformedCounts {
                total: 6,
                size: 1,
                magic: 1,
                version: 1,
                kind: 1,
                non_finite: 2
            }
        );
    }
}
