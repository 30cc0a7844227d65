//! Records the git commit the engine is built from (`softbody._core.build_commit`).

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let commit = git(&["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into());
    // Only the engine's own sources count: a dirty viewer does not change the engine.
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
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/index");
    for path in ["rust", "cuda", "Cargo.toml"] {
        println!("cargo:rerun-if-changed={path}");
    }
}
