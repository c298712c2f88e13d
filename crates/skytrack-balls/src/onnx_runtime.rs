//! Finding and loading the ONNX Runtime shared library without the user exporting anything.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::BallError;

/// The library's file name prefix; the PyPI wheel ships `libonnxruntime.so.<version>`.
const LIB_PREFIX: &str = "libonnxruntime.so";

static RUNTIME: OnceLock<Result<(ort::environment::Environment, PathBuf), String>> =
    OnceLock::new();

/// Candidate library paths, in search order: next to the executable, in a `.venv` found by
/// walking up from the executable and from the current directory, then `ORT_DYLIB_PATH`.
pub fn candidate_paths() -> Vec<PathBuf> {
    let mut out = Vec::new();
    let exe_dir = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf));
    if let Some(dir) = &exe_dir {
        out.extend(libraries_in(dir));
    }
    let starts = exe_dir
        .into_iter()
        .chain(std::env::current_dir().ok())
        .chain(option_env!("CARGO_MANIFEST_DIR").map(PathBuf::from));
    for start in starts {
        for dir in start.ancestors() {
            let venv = dir.join(".venv");
            if venv.is_dir() {
                out.extend(venv_libraries(&venv));
            }
        }
    }
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH").filter(|p| !p.is_empty()) {
        out.push(PathBuf::from(p));
    }
    let mut seen = std::collections::HashSet::new();
    out.retain(|p| seen.insert(p.clone()));
    out
}

fn libraries_in(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut libs: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(LIB_PREFIX))
        })
        .collect();
    // Highest version first (`.so.1.32.0` sorts after `.so.1.31.0`; the bare `.so` last).
    libs.sort();
    libs.reverse();
    libs
}

fn venv_libraries(venv: &Path) -> Vec<PathBuf> {
    let Ok(lib) = std::fs::read_dir(venv.join("lib")) else {
        return Vec::new();
    };
    lib.filter_map(Result::ok)
        .map(|e| {
            e.path()
                .join("site-packages")
                .join("onnxruntime")
                .join("capi")
        })
        .flat_map(|capi| libraries_in(&capi))
        .collect()
}

/// Loads ONNX Runtime once per process (first loadable candidate); returns the environment
/// sessions are made in and the library's path.
pub fn ensure_runtime() -> Result<(ort::environment::Environment, PathBuf), BallError> {
    let result = RUNTIME.get_or_init(|| {
        let candidates = candidate_paths();
        if candidates.is_empty() {
            return Err(
                "no ONNX Runtime library found next to the executable, in a .venv \
                 (site-packages/onnxruntime/capi) or in ORT_DYLIB_PATH; run scripts/setup.sh \
                 (it installs onnxruntime>=1.31 from PyPI into .venv)"
                    .to_string(),
            );
        }
        let mut errors = Vec::new();
        for path in candidates {
            match ort::init_from(&path) {
                Ok(builder) => {
                    // The loaded library stays loaded for the process: no second candidate.
                    return match builder.with_name("skytrack").build() {
                        Ok(env) => {
                            tracing::info!(path = %path.display(), "loaded ONNX Runtime");
                            Ok((env, path))
                        }
                        Err(e) => Err(format!(
                            "ONNX Runtime {}: cannot create environment: {e}",
                            path.display()
                        )),
                    };
                }
                Err(e) => errors.push(format!("{}: {e}", path.display())),
            }
        }
        Err(format!(
            "cannot load ONNX Runtime (need >= 1.{}): {}",
            ort::MINOR_VERSION,
            errors.join("; ")
        ))
    });
    match result {
        Ok((env, path)) => Ok((env.clone(), path.clone())),
        Err(message) => Err(BallError::Runtime(message.clone())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn venv_search_finds_versioned_library() {
        let dir = std::env::temp_dir().join(format!("skytrack-balls-rt-{}", std::process::id()));
        let capi = dir.join(".venv/lib/python3.11/site-packages/onnxruntime/capi");
        std::fs::create_dir_all(&capi).unwrap();
        std::fs::write(capi.join("libonnxruntime.so.1.31.0"), b"").unwrap();
        std::fs::write(capi.join("libonnxruntime.so.1.32.0"), b"").unwrap();
        std::fs::write(capi.join("libonnxruntime_providers_shared.so"), b"").unwrap();
        let found = venv_libraries(&dir.join(".venv"));
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(found.len(), 2, "{found:?}");
        assert!(found[0].ends_with("libonnxruntime.so.1.32.0"), "{found:?}");
    }
}
