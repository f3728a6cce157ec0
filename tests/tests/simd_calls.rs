//! The built binaries call no SIMD intrinsic out of line from the project's
//! own code. An intrinsic is inlined only into a function compiled for its
//! instruction set; a lane method or closure reached outside the
//! `#[target_feature]` entry points of `lanes::dispatch` keeps a call to it
//! instead (4-10x slower, pixels unchanged, so nothing else would notice).
//!
//! The check disassembles the binaries of this test run's profile and lists
//! every function of an `rtrt_*` crate that calls or jumps to a
//! `core::core_arch` function. Dependencies are not ours to judge (the
//! Poly1305 backend calls its AVX2 helpers out of line by design). Without
//! `objdump` on the machine, or off x86-64, the test says so and passes.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

use rtrt_tests::bin;

/// The project's functions in `binary` that call a `core_arch` function,
/// each with the first intrinsic it calls; `None` when `objdump` cannot run.
fn out_of_line_intrinsic_calls(binary: &Path) -> Option<Vec<String>> {
    let mut child = Command::new("objdump")
        .args(["-d", "-C", "--no-show-raw-insn"])
        .arg(binary)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .ok()?;
    let stdout = child.stdout.take()?;
    let mut found = Vec::new();
    let mut function = String::new();
    let mut reported = false;
    for line in BufReader::new(stdout).lines() {
        let Ok(line) = line else { break };
        // A function starts with "ADDRESS <NAME>:".
        if let Some(name) = line.strip_suffix(">:").and_then(|l| l.split_once(" <")).map(|(_, n)| n) {
            function.clear();
            function.push_str(name);
            reported = false;
            continue;
        }
        let is_call = line.contains("\tcall ") || line.contains("\tjmp ");
        if is_call && !reported && line.contains("core_arch") && function.contains("rtrt_") {
            let callee = line.split_once('<').map_or(line.as_str(), |(_, c)| c.trim_end_matches('>'));
            found.push(format!("{function} calls {callee}"));
            reported = true;
        }
    }
    let status = child.wait().ok()?;
    status.success().then_some(found)
}

#[test]
fn no_project_function_calls_a_simd_intrinsic_out_of_line() {
    if !cfg!(target_arch = "x86_64") {
        eprintln!("skipped: the SIMD lanes exist only on x86-64");
        return;
    }
    for name in ["rtrt-worker", "rtrt-bench"] {
        let binary = bin(name);
        let Some(calls) = out_of_line_intrinsic_calls(&binary) else {
            eprintln!("skipped: objdump cannot disassemble {}", binary.display());
            return;
        };
        assert!(
            calls.is_empty(),
            "{name}: {} project function(s) call SIMD intrinsics out of line (a closure or lane method outside \
             a #[target_feature] entry point?):\n{}",
            calls.len(),
            calls.join("\n")
        );
    }
}
