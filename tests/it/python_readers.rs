//! The Parquet tables as a user's notebook reads them: pyarrow and Python polars, unchanged,
//! with hive partitioning. Without those packages the check is skipped and says so on the
//! terminal, unless `WHEELVIB_REQUIRE_PYTHON=1` (which `.ci/run` sets after installing them)
//! makes their absence a failure.

use std::io::Write as _;
use std::process::Command;

use crate::common::*;

fn python_has(modules: &[&str]) -> bool {
    let code = modules
        .iter()
        .map(|m| format!("import {m}"))
        .collect::<Vec<_>>()
        .join("; ");
    Command::new("python3")
        .args(["-c", &code])
        .status()
        .is_ok_and(|s| s.success())
}

/// True when `WHEELVIB_REQUIRE_PYTHON=1`: the Python packages must be there.
fn python_required() -> bool {
    std::env::var_os("WHEELVIB_REQUIRE_PYTHON").is_some_and(|v| v == "1")
}

#[test]
fn pyarrow_and_polars_read_the_tables_unchanged() {
    if !python_has(&["pyarrow", "polars"]) {
        assert!(
            !python_required(),
            "WHEELVIB_REQUIRE_PYTHON=1 but python3 cannot import pyarrow and polars \
             (python3 -m pip install pyarrow polars)"
        );
        // Straight to stderr, past the test harness's capture, so the skip is seen.
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED pyarrow_and_polars_read_the_tables_unchanged: python3 cannot import \
             pyarrow and polars (WHEELVIB_REQUIRE_PYTHON=1 makes this a failure)"
        );
        return;
    }
    let dir = tmp();
    let out = dir.path().join("out");
    simulate_ok(
        &[
            dataset("sine_2hz_5mm.csv").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--trial",
            "t1",
        ],
        dir.path(),
    );
    let rust = read_table(&out, "response", "t1", "0", None);
    let strain: Vec<f64> = rust
        .column("abdomen_pelvis_strain")
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    let sum_bits: u64 = strain.iter().fold(0u64, |a, s| a.wrapping_add(s.to_bits()));
    let script = r#"
import sys, struct
import pyarrow.dataset as ds, polars as pl
out = sys.argv[1]
t = ds.dataset(out + "/response", format="parquet", partitioning="hive").to_table()
p = pl.scan_parquet(out + "/response/**/*.parquet", hive_partitioning=True).collect()
assert t.num_rows == p.height, (t.num_rows, p.height)
assert "trial" in t.column_names and "trial" in p.columns
col = t.column("abdomen_pelvis_strain").to_pylist()
assert col == p["abdomen_pelvis_strain"].to_list()
s = 0
for v in col:
    s = (s + struct.unpack("<Q", struct.pack("<d", v))[0]) % (1 << 64)
md = ds.dataset(out + "/response", format="parquet").files
import pyarrow.parquet as pq
meta = pq.read_metadata(md[0]).metadata
assert b"wheelvib.version" in meta and b"wheelvib.units" in meta, meta.keys()
for table in ("windows", "alarms", "exposure"):
    pl.scan_parquet(out + "/" + table + "/**/*.parquet", hive_partitioning=True).collect()
print(t.num_rows, s)
"#;
    let o = Command::new("python3")
        .args(["-c", script, out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = String::from_utf8_lossy(&o.stdout);
    let mut it = text.split_whitespace();
    let rows: usize = it.next().unwrap().parse().unwrap();
    let bits: u64 = it.next().unwrap().parse().unwrap();
    assert_eq!(rows, rust.height());
    assert_eq!(
        bits, sum_bits,
        "pyarrow reads the same doubles, bit for bit"
    );
}
