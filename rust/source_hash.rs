//! The hash of the engine's sources: build.rs compiles it into `softbody._core.source_hash`,
//! and `softbody._core.hash_checkout` recomputes it for a checkout, so that a device
//! script can refuse an engine built from other sources. One implementation for both
//! (build.rs includes this file).

use std::path::{Path, PathBuf};

/// The files whose content defines the engine, relative to `root`, sorted: the manifest,
/// the build script, every Rust file under rust/ and the CUDA sources under cuda/.
pub fn engine_sources(root: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = vec!["Cargo.toml".into(), "build.rs".into()];
    for (dir, exts) in [("rust", &["rs"][..]), ("cuda", &["cu", "h"][..])] {
        walk(root, Path::new(dir), exts, &mut files);
    }
    files.sort();
    files
}

fn walk(root: &Path, dir: &Path, exts: &[&str], out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(root.join(dir)) else {
        return;
    };
    for e in entries.flatten() {
        let rel = dir.join(e.file_name());
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            walk(root, &rel, exts, out);
        } else if rel
            .extension()
            .is_some_and(|x| exts.iter().any(|e| x == *e))
        {
            out.push(rel);
        }
    }
}

/// FNV-1a (64 bit) over each file's path (with '/') and bytes, in sorted order.
pub fn source_hash(root: &Path) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut feed = |bytes: &[u8]| {
        for &b in bytes {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for f in engine_sources(root) {
        let name = f.to_string_lossy().replace('\\', "/");
        feed(name.as_bytes());
        feed(&[0]);
        feed(&std::fs::read(root.join(&f)).unwrap_or_default());
        feed(&[0]);
    }
    format!("{h:016x}")
}
