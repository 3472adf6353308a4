//! The CRC-16 that closes every LMS2xx telegram.
//!
//! SICK's reference algorithm from the LMS2xx telegram listing ("Formation of the CRC16
//! checksum"), as implemented by sicktoolbox (`SickLMS2xxMessage::_computeCRC`) and Player's
//! `sicklms200` driver (`CreateCRC`): generator polynomial 0x8005, initial value 0, and, unlike a
//! textbook CRC, each step XORs in the current byte as the low half and the previous byte as the
//! high half of a 16-bit word. It runs over everything from STX to the last data byte and is sent
//! low byte first.

/// The generator polynomial.
pub const POLYNOMIAL: u16 = 0x8005;

/// CRC-16 of `bytes` by the SICK reference algorithm.
pub fn crc16(bytes: &[u8]) -> u16 {
    let mut crc: u16 = 0;
    let mut previous: u8 = 0;
    for &byte in bytes {
        crc = if crc & 0x8000 != 0 { ((crc & 0x7fff) << 1) ^ POLYNOMIAL } else { crc << 1 };
        crc ^= u16::from(byte) | (u16::from(previous) << 8);
        previous = byte;
    }
    crc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_telegrams() {
        // Switch to continuous output (0x20 0x24), the reference telegram.
        assert_eq!(crc16(&[0x02, 0x00, 0x02, 0x00, 0x20, 0x24]).to_le_bytes(), [0x34, 0x08]);
        // Status request (0x31).
        assert_eq!(crc16(&[0x02, 0x00, 0x01, 0x00, 0x31]).to_le_bytes(), [0x15, 0x12]);
    }

    #[test]
    fn empty_input_is_zero() {
        assert_eq!(crc16(&[]), 0);
    }
}
