//! Records what the engine is built from: the git commit (`softbody._core.build_commit`)
//! and a hash of the engine's sources (`softbody._core.source_hash`), which a device
//! script recomputes from its checkout to refuse an engine built from other sources.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The files whose content defines the engine, sorted by name (keep in step with
/// scripts/source_hash.py).
fn engine_sources() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = ["Cargo.toml", "build.rs"]
        .iter()
        .map(PathBuf::from)
        .collect();
    for (dir, ext) in [("rust", "rs"), ("cuda", "cu")] {
        walk(Path::new(dir), ext, &mut files);
    }
    files.sort_by_key(|f| name(f));
    files
}

/// Every file under dir (subfolders too) whose name ends in .ext.
fn walk(dir: &Path, ext: &str, files: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            walk(&p, ext, files);
        } else if p.extension().is_some_and(|x| x == ext) {
            files.push(p);
        }
    }
}

/// A file's path as the hash sees it: relative, with forward slashes.
fn name(f: &Path) -> String {
    f.to_string_lossy().replace('\\', "/")
}

/// FNV-1a (64 bit) over each file's path and bytes, in sorted order.
fn source_hash(files: &[PathBuf]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut feed = |bytes: &[u8]| {
        for &b in bytes {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for f in files {
        feed(name(f).as_bytes());
        feed(&[0]);
        feed(&std::fs::read(f).unwrap_or_default());
        feed(&[0]);
    }
    format!("{h:016x}")
}

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let files = engine_sources();
    let commit = git(&["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into());
    let dirty = git(&[
        "status",
        "--porcelain",
        "--",
        "rust",
        "cuda",
        "Cargo.toml",
        "build.rs",
    ])
    .is_some_and(|s| !s.is_empty());
    let suffix = if dirty { "+dirty" } else { "" };
    println!("cargo:rustc-env=SOFTBODY_BUILD_COMMIT={commit}{suffix}");
    println!(
        "cargo:rustc-env=SOFTBODY_SOURCE_HASH={}",
        source_hash(&files)
    );
    for f in &files {
        println!("cargo:rerun-if-changed={}", f.display());
    }
    for dir in ["rust", "cuda"] {
        if Path::new(dir).exists() {
            println!("cargo:rerun-if-changed={dir}");
        }
    }
}
