//! Fuzz target: the `.mlsm` shape-module reader on arbitrary bytes. The checksum would stop
//! almost every mutation at the door, so the target also reads the bytes re-sealed: the layout
//! (magic, version, header, payload; see crates/latent/src/store.rs) taken as the lengths say,
//! and a valid FNV-1a checksum appended, to reach the header, array and consistency checks.
#![no_main]

use modlat_latent::fnv1a;

/// Takes magic, version, header and payload as their length fields say (clamped to the data)
/// and appends the checksum they need.
fn reseal(data: &[u8]) -> Option<Vec<u8>> {
    let u64_at = |at: usize| -> Option<u64> { Some(u64::from_le_bytes(data.get(at..at + 8)?.try_into().ok()?)) };
    let header_len = usize::try_from(u64_at(12)?).ok()?.min(data.len().saturating_sub(20));
    let header = data.get(20..20 + header_len)?;
    let payload_at = 20 + header_len;
    let payload_len = usize::try_from(u64_at(payload_at)?).ok()?.min(data.len().saturating_sub(payload_at + 8));
    let payload = data.get(payload_at + 8..payload_at + 8 + payload_len)?;
    let mut out = data[..payload_at + 8].to_vec();
    out[payload_at..payload_at + 8].copy_from_slice(&(payload_len as u64).to_le_bytes());
    out[12..20].copy_from_slice(&(header_len as u64).to_le_bytes());
    out.extend_from_slice(payload);
    out.extend_from_slice(&fnv1a(&[header, payload]).to_le_bytes());
    Some(out)
}

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = modlat_latent::ShapeModule::from_bytes(data, None);
    if let Some(sealed) = reseal(data) {
        let _ = modlat_latent::ShapeModule::from_bytes(&sealed, None);
    }
});
