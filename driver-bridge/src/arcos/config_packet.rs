//! The CONFIGpac (packet type 0x20) a robot sends when it gets the CONFIG command (18): its
//! identity and its operating limits.
//!
//! Layout (integers little-endian, strings NUL-terminated): robot class, subclass, serial
//! number, a byte (four-motor flag), RotVelTop, TransVelTop, RotAccTop, TransAccTop, PwmMax
//! (ints), robot name, SIP cycle (byte, ms), host baud, AUX1 baud (bytes), gripper, front sonar
//! (ints), rear sonar (byte), low battery (0.1 V), RevCount, Watchdog (ms) (ints), P2Mpacs
//! (byte), StallVal, StallCount, JoyVel, JoyRVel, RotVelMax, TransVelMax, RotAcc, RotDecel,
//! RotKP, RotKV, RotKI, TransAcc, TransDecel, TransKP, TransKV, TransKI (ints); later firmware
//! appends more, which is read past here. References: Pioneer 3 Operations Manual table
//! "CONFIGpac", AMRISim `EmulatePioneer::handleCommand` (case CONFIG).

use super::packet::{self, Packet};

/// Packet type of a CONFIGpac.
pub const TYPE_CONFIG: u8 = 0x20;
/// The AUTOBAUD byte of a controller that takes HOSTBAUD.
const AUTOBAUD_ON: u8 = 2;

/// The fields of a CONFIGpac the bridge uses or logs; device units.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ConfigPacket {
    /// Robot class, e.g. `Pioneer`.
    pub class: String,
    /// Subclass, e.g. `p3dx-sh`.
    pub subclass: String,
    /// Serial number.
    pub serial: String,
    /// Absolute maximum rotational velocity, deg/s.
    pub rot_vel_top: i16,
    /// Absolute maximum translational velocity, mm/s.
    pub trans_vel_top: i16,
    /// Absolute maximum rotational acceleration, deg/s².
    pub rot_acc_top: i16,
    /// Absolute maximum translational acceleration, mm/s².
    pub trans_acc_top: i16,
    /// Robot name.
    pub name: String,
    /// SIP cycle, ms.
    pub sip_cycle_ms: u8,
    /// Host serial rate now, as a HOSTBAUD index (0 = 9600 .. 4 = 115200).
    pub host_baud: u8,
    /// Firmware watchdog, ms: the motors stop after this long without a client packet.
    pub watchdog_ms: u16,
    /// Current maximum rotational velocity, deg/s.
    pub rot_vel_max: i16,
    /// Current maximum translational velocity, mm/s.
    pub trans_vel_max: i16,
    /// Current rotational acceleration, deg/s².
    pub rot_acc: i16,
    /// Current rotational deceleration, deg/s².
    pub rot_decel: i16,
    /// Current translational acceleration, mm/s².
    pub trans_acc: i16,
    /// Current translational deceleration, mm/s².
    pub trans_decel: i16,
    /// The controller switches its host line with HOSTBAUD (the AUTOBAUD byte is 2; ARIA's
    /// `getResetBaud`). Older firmware that ends the packet before it: `false`.
    pub autobaud: bool,
}

/// A CONFIGpac that could not be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ConfigPacketError {
    /// Not packet type 0x20.
    #[error("packet type 0x{id:02X} at byte 3 is not a CONFIGpac (0x20)")]
    NotConfig {
        /// The type found.
        id: u8,
    },
    /// The packet ends inside a field.
    #[error("CONFIGpac: field {field} at byte {byte} is past the end of the packet")]
    Truncated {
        /// Field name.
        field: &'static str,
        /// Byte number where it starts.
        byte: usize,
    },
}

struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn err(&self, field: &'static str) -> ConfigPacketError {
        ConfigPacketError::Truncated { field, byte: self.pos + 4 }
    }
    fn string(&mut self, field: &'static str) -> Result<String, ConfigPacketError> {
        let rest = self.data.get(self.pos..).ok_or_else(|| self.err(field))?;
        let len = rest.iter().position(|&b| b == 0).ok_or_else(|| self.err(field))?;
        let text = String::from_utf8_lossy(&rest[..len]).into_owned();
        self.pos += len + 1;
        Ok(text)
    }
    fn u8(&mut self, field: &'static str) -> Result<u8, ConfigPacketError> {
        let b = *self.data.get(self.pos).ok_or_else(|| self.err(field))?;
        self.pos += 1;
        Ok(b)
    }
    fn i16(&mut self, field: &'static str) -> Result<i16, ConfigPacketError> {
        let b = self.data.get(self.pos..self.pos + 2).ok_or_else(|| self.err(field))?;
        self.pos += 2;
        Ok(i16::from_le_bytes([b[0], b[1]]))
    }
}

impl ConfigPacket {
    /// Decodes a CONFIGpac.
    pub fn decode(packet: Packet<'_>) -> Result<Self, ConfigPacketError> {
        if packet.id != TYPE_CONFIG {
            return Err(ConfigPacketError::NotConfig { id: packet.id });
        }
        let mut r = Reader { data: packet.data, pos: 0 };
        let mut c = ConfigPacket {
            class: r.string("ROBOT_TYPE")?,
            subclass: r.string("SUBTYPE")?,
            serial: r.string("SERNUM")?,
            ..ConfigPacket::default()
        };
        r.u8("4MOTS")?;
        c.rot_vel_top = r.i16("ROTVELTOP")?;
        c.trans_vel_top = r.i16("TRANSVELTOP")?;
        c.rot_acc_top = r.i16("ROTACCTOP")?;
        c.trans_acc_top = r.i16("TRANSACCTOP")?;
        r.i16("PWMMAX")?;
        c.name = r.string("NAME")?;
        c.sip_cycle_ms = r.u8("SIPCYCLE")?;
        c.host_baud = r.u8("HOSTBAUD")?;
        r.u8("AUX1BAUD")?;
        r.i16("GRIPPER")?;
        r.i16("FRONT_SONAR")?;
        r.u8("REAR_SONAR")?;
        r.i16("LOWBATTERY")?;
        r.i16("REVCOUNT")?;
        c.watchdog_ms = r.i16("WATCHDOG")? as u16;
        r.u8("P2MPACS")?;
        r.i16("STALLVAL")?;
        r.i16("STALLCOUNT")?;
        r.i16("JOYVEL")?;
        r.i16("JOYRVEL")?;
        c.rot_vel_max = r.i16("ROTVELMAX")?;
        c.trans_vel_max = r.i16("TRANSVELMAX")?;
        c.rot_acc = r.i16("ROTACC")?;
        c.rot_decel = r.i16("ROTDECEL")?;
        r.i16("ROTKP")?;
        r.i16("ROTKV")?;
        r.i16("ROTKI")?;
        c.trans_acc = r.i16("TRANSACC")?;
        c.trans_decel = r.i16("TRANSDECEL")?;
        // TRANSKP, TRANSKV, TRANSKI, FRONTBUMPS, REARBUMPS, CHARGER, SONARCYCLE, then AUTOBAUD;
        // firmware older than AUTOBAUD ends earlier.
        let rest = r.data.get(r.pos..).unwrap_or_default();
        c.autobaud = rest.get(6 + 4) == Some(&AUTOBAUD_ON);
        Ok(c)
    }

    /// Appends the packet to `out`, with zeros for the fields not kept here and AMRISim's
    /// trailing fields, so ARIA's reader finds everything it looks for. Errors only if the
    /// strings are too long for one packet.
    pub fn encode(&self, out: &mut Vec<u8>) -> Result<(), packet::EncodeError> {
        let mut d: Vec<u8> = Vec::with_capacity(160);
        let s = |d: &mut Vec<u8>, t: &str| {
            d.extend(t.bytes().filter(|&b| b != 0));
            d.push(0);
        };
        let i = |d: &mut Vec<u8>, v: i16| d.extend_from_slice(&v.to_le_bytes());
        s(&mut d, &self.class);
        s(&mut d, &self.subclass);
        s(&mut d, &self.serial);
        d.push(0); // 4MOTS
        for v in [self.rot_vel_top, self.trans_vel_top, self.rot_acc_top, self.trans_acc_top, 0] {
            i(&mut d, v);
        }
        s(&mut d, &self.name);
        d.extend_from_slice(&[self.sip_cycle_ms, self.host_baud, 0]); // SIPCYCLE, HOSTBAUD, AUX1BAUD
        i(&mut d, 0); // GRIPPER
        i(&mut d, 1); // FRONT_SONAR
        d.push(1); // REAR_SONAR
        i(&mut d, 0); // LOWBATTERY
        i(&mut d, 0); // REVCOUNT
        i(&mut d, self.watchdog_ms as i16);
        d.push(0); // P2MPACS
        for v in [0, 0, 0, 0, self.rot_vel_max, self.trans_vel_max, self.rot_acc, self.rot_decel, 0, 0, 0] {
            i(&mut d, v);
        }
        for v in [self.trans_acc, self.trans_decel, 0, 0, 0] {
            i(&mut d, v);
        }
        // FRONTBUMPS, REARBUMPS, CHARGER, SONARCYCLE, AUTOBAUD, HASGYRO, DRIFTFACTOR (int),
        // AUX2BAUD, AUX3BAUD, TICKSMM (int), SHUTDOWNVOLTS (int), version string.
        d.extend_from_slice(&[0, 0, 0, 0, if self.autobaud { AUTOBAUD_ON } else { 0 }]);
        d.extend_from_slice(&[0; 9]);
        s(&mut d, "1.0");
        packet::encode(TYPE_CONFIG, &d, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_names_truncation() {
        let c = ConfigPacket {
            class: "Pioneer".into(),
            subclass: "p3dx-sh".into(),
            serial: "EMU".into(),
            rot_vel_top: 500,
            trans_vel_top: 2200,
            rot_acc_top: 300,
            trans_acc_top: 1000,
            name: "mmae-emulator".into(),
            sip_cycle_ms: 100,
            watchdog_ms: 2000,
            rot_vel_max: 300,
            trans_vel_max: 1500,
            rot_acc: 100,
            rot_decel: 100,
            trans_acc: 300,
            trans_decel: 300,
            host_baud: 2,
            autobaud: true,
        };
        let mut wire = Vec::new();
        c.encode(&mut wire).unwrap();
        let packet = Packet { id: wire[3], data: &wire[4..wire.len() - 2] };
        assert_eq!(ConfigPacket::decode(packet).unwrap(), c);
        // Firmware that ends after TRANSDECEL: no AUTOBAUD.
        let old = Packet { id: TYPE_CONFIG, data: &wire[4..wire.len() - 2 - 24] };
        assert!(!ConfigPacket::decode(old).unwrap().autobaud);
        let short = Packet { id: TYPE_CONFIG, data: &wire[4..30] };
        let err = ConfigPacket::decode(short).unwrap_err();
        assert!(err.to_string().starts_with("CONFIGpac: field"), "{err}");
        assert!(ConfigPacket::decode(Packet { id: 0x32, data: &[] }).is_err());
    }
}
