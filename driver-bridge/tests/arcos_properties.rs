//! Property tests of the ARCOS codec: round trips, resynchronisation after garbage and corrupted
//! packets, and the fuzz entry point on random bytes.

use mmae_driver_bridge::arcos::command::{Argument, Command};
use mmae_driver_bridge::arcos::packet::{self, MAX_DATA_LEN, PacketParser};
use mmae_driver_bridge::arcos::sip::{MAX_SONAR_READINGS, SipIo, SonarReading, StandardSip};
use mmae_driver_bridge::arcos::{Packet, fuzz_parse};
use proptest::prelude::*;

/// Packets whose bytes contain no 0xFA, so no false header can form inside them.
fn clean_packet() -> impl Strategy<Value = (u8, Vec<u8>)> {
    let byte = any::<u8>().prop_filter("not a header byte", |b| *b != 0xFA);
    (byte.clone(), prop::collection::vec(byte, 0..=40)).prop_filter("checksum without 0xFA", |(id, data)| {
        let mut wire = Vec::new();
        packet::encode(*id, data, &mut wire).is_ok() && !wire[2..].contains(&0xFA)
    })
}

fn parse(parser: &mut PacketParser, bytes: &[u8]) -> Vec<(u8, Vec<u8>)> {
    let mut out = Vec::new();
    parser.feed(bytes, |r| {
        if let Ok(p) = r {
            out.push((p.id, p.data.to_vec()));
        }
    });
    out
}

fn sip_strategy() -> impl Strategy<Value = StandardSip> {
    let fixed = (
        any::<bool>(),
        0u16..0x8000,
        0u16..0x8000,
        any::<i16>(),
        any::<i16>(),
        any::<i16>(),
        any::<u8>(),
        any::<u16>(),
        any::<i16>(),
        any::<u16>(),
        any::<u8>(),
    );
    let sonar = prop::collection::vec((0u8..32, any::<u16>()), 0..=MAX_SONAR_READINGS);
    let optional = (
        prop::option::of((any::<u16>(), any::<u8>(), any::<u8>(), any::<u8>())),
        prop::option::of(any::<u16>()),
        prop::option::of(any::<u8>()),
        prop::option::of(any::<i16>()),
        prop::option::of(any::<u16>()),
    );
    (fixed, sonar, optional).prop_map(|(f, sonar, o)| {
        let mut sip = StandardSip {
            moving: f.0,
            x: f.1,
            y: f.2,
            th: f.3,
            left_vel: f.4,
            right_vel: f.5,
            battery_dv: f.6,
            stall_bumpers: f.7,
            control: f.8,
            flags: f.9,
            compass: f.10,
            sonar_count: sonar.len() as u8,
            ..StandardSip::default()
        };
        for (slot, (disc, range)) in sip.sonar.iter_mut().zip(sonar) {
            *slot = SonarReading { disc, range };
        }
        // A group after a present one is written (as zeros) when absent, so it decodes present.
        let (io, battery, charge, rot, fault) = o;
        let last = [io.is_some(), battery.is_some(), charge.is_some(), rot.is_some(), fault.is_some()]
            .iter()
            .rposition(|&p| p)
            .map_or(0, |i| i + 1);
        sip.io = io.map(|(a, b, c, d)| SipIo { analog_selected: a, analog: b, digin: c, digout: d });
        if last >= 1 {
            sip.io.get_or_insert_with(SipIo::default);
        }
        sip.battery_x10 = if last >= 2 { Some(battery.unwrap_or(0)) } else { None };
        sip.charge_state = if last >= 3 { Some(charge.unwrap_or(0)) } else { None };
        sip.rot_vel_x10 = if last >= 4 { Some(rot.unwrap_or(0)) } else { None };
        sip.fault_flags = fault;
        sip
    })
}

proptest! {
    #[test]
    fn encode_then_parse_round_trips_in_any_split((id, data) in (any::<u8>(), prop::collection::vec(any::<u8>(), 0..=MAX_DATA_LEN)), split in any::<prop::sample::Index>()) {
        let mut wire = Vec::new();
        packet::encode(id, &data, &mut wire).unwrap();
        let cut = split.index(wire.len() + 1);
        let mut parser = PacketParser::new();
        let mut got = parse(&mut parser, &wire[..cut]);
        got.extend(parse(&mut parser, &wire[cut..]));
        prop_assert_eq!(got, vec![(id, data)]);
        prop_assert_eq!(parser.stats().dropped_bytes, 0);
    }

    #[test]
    fn resynchronises_after_garbage_and_counts_it(
        packets in prop::collection::vec(clean_packet(), 1..6),
        garbage in prop::collection::vec(prop::collection::vec(any::<u8>().prop_filter("no header byte", |b| *b != 0xFA), 0..50), 6),
    ) {
        let mut stream = Vec::new();
        let mut garbage_len = 0;
        for (i, (id, data)) in packets.iter().enumerate() {
            stream.extend_from_slice(&garbage[i]);
            garbage_len += garbage[i].len();
            packet::encode(*id, data, &mut stream).unwrap();
        }
        let mut parser = PacketParser::new();
        prop_assert_eq!(parse(&mut parser, &stream), packets);
        prop_assert_eq!(parser.stats().dropped_bytes, garbage_len as u64);
        prop_assert_eq!(parser.pending(), 0);
    }

    #[test]
    fn a_corrupted_packet_is_rejected_and_its_neighbours_survive(
        a in clean_packet(), b in clean_packet(), c in clean_packet(),
        at in any::<prop::sample::Index>(), flip in 1u8..=255,
    ) {
        let mut stream = Vec::new();
        packet::encode(a.0, &a.1, &mut stream).unwrap();
        let start = stream.len();
        packet::encode(b.0, &b.1, &mut stream).unwrap();
        let end = stream.len();
        packet::encode(c.0, &c.1, &mut stream).unwrap();
        // Any byte after the byte count: body or checksum. Keep the result free of 0xFA.
        let i = start + 3 + at.index(end - start - 3);
        stream[i] ^= flip;
        prop_assume!(stream[i] != 0xFA);
        let mut parser = PacketParser::new();
        prop_assert_eq!(parse(&mut parser, &stream), vec![a, c]);
        prop_assert_eq!(parser.stats().checksum_errors, 1);
        prop_assert_eq!(parser.stats().dropped_bytes, (end - start) as u64);
    }

    #[test]
    fn every_byte_is_delivered_dropped_or_pending(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        let mut parser = PacketParser::new();
        let mut delivered = 0u64;
        parser.feed(&bytes, |r| if let Ok(p) = r { delivered += p.data.len() as u64 + 6 });
        prop_assert_eq!(delivered + parser.stats().dropped_bytes + parser.pending() as u64, bytes.len() as u64);
    }

    #[test]
    fn sips_round_trip(sip in sip_strategy()) {
        let mut wire = Vec::new();
        sip.encode(&mut wire);
        let mut parser = PacketParser::new();
        let mut decoded = None;
        parser.feed(&wire, |r| decoded = Some(StandardSip::decode(r.unwrap())));
        prop_assert_eq!(decoded, Some(Ok(sip)));
    }

    #[test]
    fn int_commands_round_trip(value in -65535i32..=65535, which in 0usize..6, left in any::<i8>(), right in any::<i8>()) {
        let command = match which {
            0 => Command::Vel(value),
            1 => Command::RotVel(value),
            2 => Command::SetAccel(value),
            3 => Command::Vel2 { left, right },
            4 => Command::Enable(value != 0),
            _ => Command::Other { id: 200, arg: Argument::Int(value) },
        };
        let mut wire = Vec::new();
        command.encode(&mut wire).unwrap();
        let decoded = Command::decode(Packet { id: wire[3], data: &wire[4..wire.len() - 2] });
        prop_assert_eq!(decoded, Ok(command));
    }

    #[test]
    fn fuzz_entry_point_survives_random_bytes(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        fuzz_parse(&bytes);
    }

    #[test]
    fn fuzz_entry_point_survives_mutated_packets(sip in sip_strategy(), at in any::<prop::sample::Index>(), flip in any::<u8>()) {
        let mut wire = vec![0xFA, 0xFB, 0x03, 0x00, 0x00, 0x00];
        sip.encode(&mut wire);
        let i = at.index(wire.len());
        wire[i] ^= flip;
        fuzz_parse(&wire);
    }
}
