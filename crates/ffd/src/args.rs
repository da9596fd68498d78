//! Parsers for command-line values.

/// Parses `N` comma-separated finite numbers.
pub fn parse_numbers<const N: usize>(text: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!(
            "expected {N} comma-separated numbers, got {}",
            parts.len()
        ));
    }
    let mut out = [0.0; N];
    for (slot, part) in out.iter_mut().zip(&parts) {
        let v: f64 = part
            .parse()
            .map_err(|_| format!("'{part}' is not a number"))?;
        if !v.is_finite() {
            return Err(format!("'{part}' is not a finite number"));
        }
        *slot = v;
    }
    Ok(out)
}

/// Parses three comma-separated finite numbers (a point or a direction).
pub fn parse_vec3(text: &str) -> Result<[f64; 3], String> {
    parse_numbers::<3>(text)
}

/// Parses five comma-separated finite numbers (q1..q5).
pub fn parse_joints(text: &str) -> Result<[f64; 5], String> {
    parse_numbers::<5>(text)
}

/// Parses one finite number.
pub fn parse_finite(text: &str) -> Result<f64, String> {
    Ok(parse_numbers::<1>(text)?[0])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_counted_and_checked() {
        assert_eq!(parse_vec3("1, -2,3e1"), Ok([1.0, -2.0, 30.0]));
        assert!(parse_vec3("1,2").unwrap_err().contains("got 2"));
        assert!(parse_vec3("1,2,NaN").unwrap_err().contains("finite"));
        assert!(parse_vec3("1,2,x").unwrap_err().contains("not a number"));
        assert!(parse_joints("1,2,3,4,inf").is_err());
    }
}
