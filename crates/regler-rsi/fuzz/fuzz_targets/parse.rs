//! Fuzz the RSI parsers: any bytes, never a panic; an accepted packet has finite axes and
//! survives a rebuild/parse round trip.
#![no_main]

use libfuzzer_sys::fuzz_target;
use regler_rsi::protocol::{self, Parsed, ProtocolConfig, ReplyBuffer};

fuzz_target!(|data: &[u8]| {
    let cfg = ProtocolConfig::default();
    if let Ok(Parsed::Packet(p)) = protocol::parse(data, &cfg) {
        let axes = p.aipos.expect("accepted packets have axes");
        assert!(axes.iter().all(|v| v.is_finite()));
        let mut b = ReplyBuffer::default();
        if protocol::build_robot_packet(&mut b, &cfg, &p).is_ok() {
            assert!(matches!(protocol::parse(b.as_bytes(), &cfg), Ok(Parsed::Packet(_))));
        }
    }
    let _ = protocol::parse_reply(data, &cfg);
});
