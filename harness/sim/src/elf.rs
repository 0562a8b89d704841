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
    let h = header(bytes)?;
    check_segments(bytes, &h)?;
    if h.shnum == 0 {
        return Ok(ElfInfo::default());
    }
    let sections = sections(bytes, &h)?;
    symbols(bytes, &sections)
}

/// A header field (the error names where the file was cut).
fn field16(bytes: &[u8], o: usize) -> Result<u16, String> {
    u16_at(bytes, o).ok_or_else(|| format!("header cut at byte {o}"))
}

fn field32(bytes: &[u8], o: usize) -> Result<u32, String> {
    u32_at(bytes, o).ok_or_else(|| format!("header cut at byte {o}"))
}

/// What the ELF header says about the program and section headers.
struct Header {
    phoff: u32,
    phnum: u16,
    shoff: u32,
    shentsize: u16,
    shnum: u16,
}

/// The ELF header: the magic, 32-bit little-endian, for the AVR, with
/// program headers inside the file.
fn header(bytes: &[u8]) -> Result<Header, String> {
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
    let machine = field16(bytes, 18)?;
    if machine != EM_AVR {
        return Err(format!("an ELF for machine {machine}, not for the AVR (83)"));
    }
    let (phoff, shoff) = (field32(bytes, 28)?, field32(bytes, 32)?);
    let phentsize = field16(bytes, 42)?;
    let phnum = field16(bytes, 44)?;
    let (shentsize, shnum) = (field16(bytes, 46)?, field16(bytes, 48)?);
    if phnum == 0 {
        return Err("no program headers: nothing to load".into());
    }
    if phentsize != 32 || !inside(len, phoff, u32::from(phnum) * 32) {
        return Err(format!(
            "program headers ({phnum} at byte {phoff}) run past the end of the file ({len} bytes): truncated?"
        ));
    }
    Ok(Header { phoff, phnum, shoff, shentsize, shnum })
}

/// Every segment's bytes inside the file.
fn check_segments(bytes: &[u8], h: &Header) -> Result<(), String> {
    let len = bytes.len();
    for i in 0..usize::from(h.phnum) {
        let p = h.phoff as usize + i * 32;
        let (off, filesz) = (field32(bytes, p + 4)?, field32(bytes, p + 16)?);
        if !inside(len, off, filesz) {
            return Err(format!(
                "segment {i} ({filesz} bytes at byte {off}) runs past the end of the file ({len} bytes): truncated?"
            ));
        }
    }
    Ok(())
}

/// The section headers (type, offset, size, link), each section's bytes
/// inside the file (but for NOBITS ones).
fn sections(bytes: &[u8], h: &Header) -> Result<Vec<(u32, u32, u32, u32)>, String> {
    let (len, shoff, shnum) = (bytes.len(), h.shoff, h.shnum);
    if h.shentsize != 40 || !inside(len, shoff, u32::from(shnum) * 40) {
        return Err(format!(
            "section headers ({shnum} at byte {shoff}) run past the end of the file ({len} bytes): truncated?"
        ));
    }
    let mut out = Vec::with_capacity(usize::from(shnum));
    for i in 0..usize::from(shnum) {
        let s = shoff as usize + i * 40;
        let (kind, off, size, link) =
            (field32(bytes, s + 4)?, field32(bytes, s + 16)?, field32(bytes, s + 20)?, field32(bytes, s + 24)?);
        if kind != SHT_NOBITS && !inside(len, off, size) {
            return Err(format!(
                "section {i} ({size} bytes at byte {off}) runs past the end of the file ({len} bytes): truncated?"
            ));
        }
        out.push((kind, off, size, link));
    }
    Ok(out)
}

/// The heap symbols of every symbol table.
fn symbols(bytes: &[u8], sections: &[(u32, u32, u32, u32)]) -> Result<ElfInfo, String> {
    let mut info = ElfInfo::default();
    for &(kind, off, size, link) in sections {
        if kind != SHT_SYMTAB || link as usize >= sections.len() {
            continue;
        }
        let (_, str_off, str_size, _) = sections[link as usize];
        let Some(strtab) = bytes.get(str_off as usize..(str_off as usize).saturating_add(str_size as usize)) else {
            continue;
        };
        for k in 0..(size / 16) as usize {
            let e = off as usize + k * 16;
            let (name, value) = (field32(bytes, e)?, field32(bytes, e + 4)?);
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
