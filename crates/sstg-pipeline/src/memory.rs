//! Peak resident memory, per stage: Linux's high-water mark (`VmHWM` in `/proc/self/status`), reset before a
//! stage by writing `5` to `/proc/self/clear_refs` (Linux ≥ 4.0), so a stage's figure is the most the process held
//! while it ran, what earlier stages left behind included. Elsewhere, or where `/proc` is not writable, the
//! figures are `None` and reports say so rather than show the process's peak as a stage's.

use std::fs;

/// Resets the high-water mark. Returns whether it was reset (false where the kernel does not offer it).
pub fn reset_peak() -> bool {
    use std::io::Write as _;
    // A kernel control file, not data: it is written in place (an atomic rename cannot reach /proc).
    fs::OpenOptions::new().write(true).open("/proc/self/clear_refs").and_then(|mut f| f.write_all(b"5")).is_ok()
}

/// The resident high-water mark since the last [`reset_peak`] (or since the process started), bytes.
pub fn peak_bytes() -> Option<u64> {
    status_kib("VmHWM:").map(|k| k * 1024)
}

/// Resident memory now, bytes.
pub fn resident_bytes() -> Option<u64> {
    status_kib("VmRSS:").map(|k| k * 1024)
}

fn status_kib(field: &str) -> Option<u64> {
    let status = fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(field))?;
    line[field.len()..].trim().trim_end_matches("kB").trim().parse().ok()
}

/// A stage's peak, measured around `f`: `None` when the mark cannot be reset.
pub fn measure<T>(f: impl FnOnce() -> T) -> (T, Option<u64>) {
    let reset = reset_peak();
    let out = f();
    (out, if reset { peak_bytes() } else { None })
}

/// Bytes as whole MiB, or "–".
pub fn mib(bytes: Option<u64>) -> String {
    bytes.map_or_else(|| "–".to_owned(), |b| format!("{:.0}", b as f64 / (1024.0 * 1024.0)))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// On Linux the mark follows an allocation that is touched, and a reset brings it back down.
    #[test]
    fn the_peak_follows_a_touched_allocation_and_resets() {
        let Some(before) = peak_bytes() else { return };
        let (len, peak) = measure(|| {
            let v = vec![1u8; 256 << 20];
            v.iter().map(|b| usize::from(*b)).sum::<usize>()
        });
        assert_eq!(len, 256 << 20);
        let Some(peak) = peak else { return };
        assert!(peak >= 256 << 20, "peak {peak} after touching 256 MiB (before {before})");
        assert!(reset_peak());
        assert!(peak_bytes().unwrap() < peak, "a reset brings the mark down to what is resident now");
        assert!(resident_bytes().is_some());
    }
}
