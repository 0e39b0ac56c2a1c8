//! CRC-64 ECMA-182 as OpenIGTLink uses it for the body (`igtl_util.c`): polynomial
//! 0x42F0E1EBA9EA3693, initial value 0, no reflection of input or output, no final xor.
//! The check value (the CRC of the ASCII bytes "123456789") is 0x6C40DF5F0B497347.

/// The ECMA-182 polynomial (x^64 implied).
pub const POLYNOMIAL: u64 = 0x42F0_E1EB_A9EA_3693;

/// The CRC of "123456789".
pub const CHECK_VALUE: u64 = 0x6C40_DF5F_0B49_7347;

const TABLE: [u64; 256] = {
    let mut table = [0u64; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = (i as u64) << 56;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & (1 << 63) != 0 {
                (crc << 1) ^ POLYNOMIAL
            } else {
                crc << 1
            };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
};

/// A running CRC, for bodies that arrive in pieces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Crc64 {
    value: u64,
}

impl Crc64 {
    /// A CRC over no bytes (0).
    pub const fn new() -> Self {
        Self { value: 0 }
    }

    /// Adds bytes.
    pub fn update(&mut self, bytes: &[u8]) {
        for &byte in bytes {
            let index = ((self.value >> 56) as u8 ^ byte) as usize;
            self.value = TABLE[index] ^ (self.value << 8);
        }
    }

    /// The CRC of the bytes added so far.
    pub const fn value(&self) -> u64 {
        self.value
    }
}

/// The CRC of `bytes`.
pub fn crc64(bytes: &[u8]) -> u64 {
    let mut crc = Crc64::new();
    crc.update(bytes);
    crc.value()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value_of_the_standard_string() {
        assert_eq!(crc64(b"123456789"), CHECK_VALUE);
        assert_eq!(crc64(b""), 0);
    }

    #[test]
    fn bitwise_definition_agrees_with_the_table() {
        // The polynomial division bit by bit, MSB first, as ECMA-182 defines it.
        let bitwise = |bytes: &[u8]| {
            let mut crc = 0u64;
            for &byte in bytes {
                crc ^= u64::from(byte) << 56;
                for _ in 0..8 {
                    crc = if crc >> 63 == 1 {
                        (crc << 1) ^ POLYNOMIAL
                    } else {
                        crc << 1
                    };
                }
            }
            crc
        };
        let data: [u8; 64] = core::array::from_fn(|i| (i as u8).wrapping_mul(37) ^ 0x5a);
        for n in 0..data.len() {
            assert_eq!(crc64(&data[..n]), bitwise(&data[..n]));
        }
        let mut split = Crc64::new();
        split.update(&data[..10]);
        split.update(&data[10..]);
        assert_eq!(split.value(), crc64(&data));
    }
}
