//! Consistent Overhead Byte Stuffing: no zero bytes inside a frame, so a
//! zero delimits frames and a receiver resynchronises at the next one.

/// COBS-encodes `data` (without the trailing delimiter).
pub fn encode(data: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(data.len() + data.len() / 254 + 2);
    let mut code_at = 0;
    out.push(0);
    let mut code: u8 = 1;
    for &b in data {
        if b == 0 {
            out[code_at] = code;
            code_at = out.len();
            out.push(0);
            code = 1;
        } else {
            out.push(b);
            code += 1;
            if code == 0xFF {
                out[code_at] = code;
                code_at = out.len();
                out.push(0);
                code = 1;
            }
        }
    }
    out[code_at] = code;
    out
}

/// Decodes one COBS block (without the delimiter). `Err(at)` names the
/// offending byte's index.
pub fn decode(data: &[u8], out: &mut Vec<u8>) -> Result<(), usize> {
    out.clear();
    let mut i = 0;
    while i < data.len() {
        let code = data[i];
        if code == 0 {
            return Err(i);
        }
        let end = i + code as usize;
        if end > data.len() {
            return Err(i);
        }
        out.extend_from_slice(&data[i + 1..end]);
        i = end;
        if code != 0xFF && i < data.len() {
            out.push(0);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips() {
        let cases: Vec<Vec<u8>> = vec![
            vec![],
            vec![0],
            vec![0, 0],
            vec![1, 2, 0, 3],
            (1..=254).collect(),
            (0..=255).collect(),
            (0..600).map(|i| (i % 7) as u8).collect(),
        ];
        let mut out = Vec::new();
        for c in cases {
            let e = encode(&c);
            assert!(!e.contains(&0), "encoded {c:?} has a zero");
            assert_eq!(decode(&e, &mut out), Ok(()));
            assert_eq!(out, c);
        }
    }

    #[test]
    fn known_vectors() {
        assert_eq!(encode(&[0x00]), [0x01, 0x01]);
        assert_eq!(encode(&[0x11, 0x22, 0x00, 0x33]), [0x03, 0x11, 0x22, 0x02, 0x33]);
        assert_eq!(encode(&[0x11, 0x00, 0x00, 0x00]), [0x02, 0x11, 0x01, 0x01, 0x01]);
    }

    #[test]
    fn rejects_overrun() {
        let mut out = Vec::new();
        assert_eq!(decode(&[0x05, 1, 2], &mut out), Err(0));
    }
}
