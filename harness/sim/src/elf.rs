//! A check of the firmware ELF before simavr sees it: simavr's loader
//! calls `exit()` on some damaged files and loads a partly truncated one
//! without a word, so every header, segment and section is checked to lie
//! inside the file here, and the symbols the stack check needs are read.

/// What the stack check needs from the ELF.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ElfInfo {
    /// `__heap_start` (avr-libc: the end of .data, .bss and .noinit; `_end`
    /// or `__bss_end` when malloc is not linked), as a data-space address;
    /// the stack must stay above it.
    pub heap_start: Option<u16>,
    /// `__brkval` (avr-libc's malloc break), as a data-space address: when
    /// non-zero, the heap ends there and the stack must stay above it.
    pub brkval: Option<u16>,
}

const EM_AVR: u16 = 83;
const SHT_SYMTAB: u32 = 2;
const SHT_NOBITS: u32 = 8;
/// AVR ELF data addresses carry this offset.
const DATA_OFFSET: u32 = 0x80_0000;

fn u16_at(b: &[u8], off: usize) -> Option<u16> {
    Some(u16::from_le_bytes(b.get(off..off.checked_add(2)?)?.try_into().ok()?))
}

fn u32_at(b: &[u8], off: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(off..off.checked_add(4)?)?.try_into().ok()?))
}

/// Checks that `range` (offset, size) lies inside a file of `len` bytes.
fn inside(len: usize, off: u32, size: u32) -> bool {
    (off as u64).checked_add(size as u64).is_some_and(|end| end <= len as u64)
}

/// Checks `bytes` as an AVR ELF file; the error says what is wrong.
pub fn check(bytes: &[u8]) -> Result<ElfInfo, String> {
    let len = bytes.len();
    if len < 52 {
        return Err(format!("{len} bytes: too short for an ELF header (52 bytes)"));
    }
    if &bytes[..4] != b"\x7fELF" {
        return Err("not an ELF file (no \\x7fELF magic)".into());
    }
    if bytes[4] != 1 || bytes[5] != 1 {
        return Err("not a 32-bit little-endian ELF (the AVR's kind)".into());
    }
    let r16 = |o| u16_at(bytes, o).ok_or_else(|| format!("header cut at byte {o}"));
    let r32 = |o| u32_at(bytes, o).ok_or_else(|| format!("header cut at byte {o}"));
    let machine = r16(18)?;
    if machine != EM_AVR {
        return Err(format!("an ELF for machine {machine}, not for the AVR (83)"));
    }
    let (phoff, shoff) = (r32(28)?, r32(32)?);
    let (phentsize, phnum, shentsize, shnum) = (r16(42)?, r16(44)?, r16(46)?, r16(48)?);
    if phnum == 0 {
        return Err("no program headers: nothing to load".into());
    }
    if phentsize != 32 || !inside(len, phoff, u32::from(phnum) * 32) {
        return Err(format!(
            "program headers ({phnum} at byte {phoff}) run past the end of the file ({len} bytes): truncated?"
        ));
    }
    for i in 0..usize::from(phnum) {
        let p = phoff as usize + i * 32;
        let (off, filesz) = (r32(p + 4)?, r32(p + 16)?);
        if !inside(len, off, filesz) {
            return Err(format!(
                "segment {i} ({filesz} bytes at byte {off}) runs past the end of the file ({len} bytes): truncated?"
            ));
        }
    }
    let mut info = ElfInfo::default();
    if shnum == 0 {
        return Ok(info);
    }
    if shentsize != 40 || !inside(len, shoff, u32::from(shnum) * 40) {
        return Err(format!(
            "section headers ({shnum} at byte {shoff}) run past the end of the file ({len} bytes): truncated?"
        ));
    }
    let section = |i: usize| -> Result<(u32, u32, u32, u32), String> {
        let s = shoff as usize + i * 40;
        Ok((r32(s + 4)?, r32(s + 16)?, r32(s + 20)?, r32(s + 24)?))
    };
    for i in 0..usize::from(shnum) {
        let (kind, off, size, _) = section(i)?;
        if kind != SHT_NOBITS && !inside(len, off, size) {
            return Err(format!(
                "section {i} ({size} bytes at byte {off}) runs past the end of the file ({len} bytes): truncated?"
            ));
        }
    }
    for i in 0..usize::from(shnum) {
        let (kind, off, size, link) = section(i)?;
        if kind != SHT_SYMTAB || link as usize >= usize::from(shnum) {
            continue;
        }
        let (_, str_off, str_size, _) = section(link as usize)?;
        let Some(strtab) = bytes.get(str_off as usize..(str_off as usize).saturating_add(str_size as usize)) else {
            continue;
        };
        for k in 0..(size / 16) as usize {
            let e = off as usize + k * 16;
            let (name, value) = (r32(e)?, r32(e + 4)?);
            let Some(rest) = strtab.get(name as usize..) else { continue };
            let name = rest.split(|&c| c == 0).next().unwrap_or_default();
            let data = |v: u32| (v >= DATA_OFFSET).then(|| (v - DATA_OFFSET) as u16);
            match name {
                b"__heap_start" => info.heap_start = data(value),
                // Without malloc linked there is no __heap_start: the end of .bss/.noinit.
                b"_end" | b"__bss_end" if info.heap_start.is_none() || name == b"_end" => {
                    info.heap_start = info.heap_start.max(data(value))
                }
                b"__brkval" => info.brkval = data(value),
                _ => {}
            }
        }
    }
    Ok(info)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn damaged_headers_are_named() {
        assert!(check(b"short").unwrap_err().contains("too short"));
        assert!(check(&[0u8; 64]).unwrap_err().contains("magic"));
        let mut h = vec![0u8; 64];
        h[..4].copy_from_slice(b"\x7fELF");
        h[4] = 1;
        h[5] = 1;
        h[18] = 62; // x86-64
        assert!(check(&h).unwrap_err().contains("machine 62"));
        h[18] = 83;
        h[28] = 52; // phoff
        h[42] = 32; // phentsize
        h[44] = 4; // phnum: 128 bytes from 52, past the 64-byte file
        assert!(check(&h).unwrap_err().contains("truncated"), "{:?}", check(&h));
    }
}
