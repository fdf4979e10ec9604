//! Byte sizes as people write them (`256MiB`) and as the ledger counts them (`u64`); pure CPU.

/// Parses `N`, `NB`, `NKiB`, `NMiB` or `NGiB` (binary units; a decimal point is allowed).
///
/// ```
/// assert_eq!(volslice::units::parse_bytes("256MiB").unwrap(), 256 << 20);
/// assert_eq!(volslice::units::parse_bytes("1.5 KiB").unwrap(), 1536);
/// assert!(volslice::units::parse_bytes("12MB").is_err());
/// ```
pub fn parse_bytes(text: &str) -> Result<u64, String> {
    let trimmed = text.trim();
    let split = trimmed
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(trimmed.len());
    let (number, unit) = trimmed.split_at(split);
    let multiplier: u64 = match unit.trim() {
        "" | "B" => 1,
        "KiB" => 1 << 10,
        "MiB" => 1 << 20,
        "GiB" => 1 << 30,
        other => {
            return Err(format!(
                "'{text}': unknown unit '{other}' (use B, KiB, MiB or GiB)"
            ))
        }
    };
    let value: f64 = number
        .parse()
        .map_err(|_| format!("'{text}' is not a size such as 256MiB"))?;
    let bytes = value * multiplier as f64;
    if !bytes.is_finite() || bytes < 0.0 || bytes > u64::MAX as f64 / 2.0 {
        return Err(format!("'{text}' is out of range"));
    }
    Ok(bytes.round() as u64)
}

/// Formats bytes with the largest binary unit that keeps the number ≥ 1.
pub fn format_bytes(bytes: u64) -> String {
    const UNITS: [(&str, u64); 3] = [("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)];
    for (name, size) in UNITS {
        if bytes >= size {
            return format!("{:.2} {name}", bytes as f64 / size as f64);
        }
    }
    format!("{bytes} B")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_each_unit() {
        assert_eq!(parse_bytes("17").unwrap(), 17);
        assert_eq!(parse_bytes("17B").unwrap(), 17);
        assert_eq!(parse_bytes("3KiB").unwrap(), 3072);
        assert_eq!(parse_bytes("2GiB").unwrap(), 2 << 30);
        assert!(parse_bytes("").is_err());
        assert!(parse_bytes("MiB").is_err());
        assert!(parse_bytes("-3MiB").is_err());
    }

    #[test]
    fn formats_round_trip_roughly() {
        assert_eq!(format_bytes(512), "512 B");
        assert_eq!(format_bytes(4 << 20), "4.00 MiB");
    }
}
