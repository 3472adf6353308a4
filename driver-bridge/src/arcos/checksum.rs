//! The ARCOS packet checksum.
//!
//! A 16-bit sum of the big-endian byte pairs of the packet body (command or packet type, then
//! the arguments), wrapping; an odd last byte is XORed into the low byte. It is sent high byte
//! first. Reference: ARIA `ArRobotPacket::calcCheckSum`, p2os `P2OSPacket::CalcChkSum`.

/// The checksum of a packet body: the command (or packet type) byte and the arguments, without
/// header, byte count and checksum.
pub fn checksum(body: &[u8]) -> u16 {
    let mut sum: u16 = 0;
    let mut pairs = body.chunks_exact(2);
    for pair in &mut pairs {
        sum = sum.wrapping_add(u16::from_be_bytes([pair[0], pair[1]]));
    }
    if let [last] = pairs.remainder() {
        sum ^= u16::from(*last);
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::checksum;

    #[test]
    fn known_packets() {
        // FA FB 06 0B 3B C8 00 D3 3B: VEL 200, the example of the Pioneer manuals.
        assert_eq!(checksum(&[0x0B, 0x3B, 0xC8, 0x00]), 0xD33B);
        // SYNC0..2 carry their own number as checksum.
        assert_eq!(checksum(&[0x00]), 0x0000);
        assert_eq!(checksum(&[0x01]), 0x0001);
        assert_eq!(checksum(&[0x02]), 0x0002);
        assert_eq!(checksum(&[]), 0);
    }

    #[test]
    fn sum_wraps_and_odd_byte_is_xored() {
        assert_eq!(checksum(&[0xFF, 0xFF, 0x00, 0x02]), 0x0001);
        assert_eq!(checksum(&[0x12, 0x34, 0x0F]), 0x1234 ^ 0x000F);
    }
}
