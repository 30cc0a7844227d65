//! Records what the engine is built from: the git commit (`softbody._core.build_commit`)
//! and a hash of the engine's sources (`softbody._core.source_hash`), which a device
//! script recomputes from its checkout to refuse an engine built from other sources.

use std::path::Path;
use std::process::Command;

#[path = "rust/source_hash.rs"]
mod source_hash;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let files = source_hash::engine_sources(root);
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
        source_hash::source_hash(root)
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
