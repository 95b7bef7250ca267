# wheelvib tasks. `just --list` shows them.
# All recipes share one build cache outside the clone (as .ci/run does).
export CARGO_TARGET_DIR := env_var_or_default("CARGO_TARGET_DIR", env_var("HOME") + "/.cache/wheelvib-target")

# The main job on the bundled default: replay -> solve -> Parquet + .rrd
run *ARGS:
    cargo run -- run {{ARGS}}

# The test suite (what CI runs)
test:
    cargo test --workspace

# Formatting and lints, as CI checks them
lint:
    cargo fmt --all -- --check
    cargo clippy --workspace --all-targets -- -D warnings

# Benchmarks: criterion benches of the pure crates, the C reference, then the end-to-end figures
bench:
    cargo bench -p wheelvib-solver -p wheelvib-exposure -p wheelvib-wire -p wheelvib-ingest
    gcc -O3 -march=native crates/solver/benches/c_baseline/dense.c -lm -o /tmp/wheelvib-dense && /tmp/wheelvib-dense
    cargo run --release -- bench

# The speed target (docs/performance.md): the solver against the C dense 22x22 update, run alternately (median and best ratios)
bench-vs-c rounds="7":
    cargo build --release
    crates/solver/benches/c_baseline/compare.sh {{rounds}}

# Open the default run's recording in the Rerun viewer 0.36 (pip install rerun-sdk==0.36.3)
view FILE="out/wheelvib.rrd":
    rerun {{FILE}}

# Regenerate the bundled datasets (same recipes as the `wheelvib synth` commands in datasets/README.md)
datasets:
    cargo run -p wheelvib-synth --example make_datasets -- datasets

# The paper's analyses with this model (tables + out/paper_fig2_acceleration_ratio.png)
paper:
    cargo run -- paper

# A trial CA plus router, solver, recorder and chair certificates for mutual TLS (docs/security.md)
certs DIR="certs" *HOSTS:
    scripts/trial-certs.sh {{DIR}} {{HOSTS}}

# Screenshots of the dashboard in the real Rerun viewer 0.36, without a GPU (default: the
# default run's recording, made first if missing). Needs `apt-get install xvfb
# mesa-vulkan-drivers xdotool` and `pip install rerun-sdk==0.36.3`; the viewer exits with
# status 102 after saving, which is expected. PNGs go to OUT (not to the repository).
shots FILE="out/wheelvib.rrd" OUT="out/shots":
    #!/bin/sh
    set -eu
    [ -f "{{FILE}}" ] || cargo run -- run
    mkdir -p "{{OUT}}"
    n=90; while [ -e /tmp/.X$n-lock ]; do n=$((n + 1)); done
    display=:$n
    Xvfb "$display" -screen 0 1600x1000x24 >/dev/null 2>&1 & xvfb=$!
    trap 'kill $xvfb 2>/dev/null || true' EXIT
    export DISPLAY="$display" XDG_RUNTIME_DIR="$(mktemp -d)" HOME="$(mktemp -d)"
    # Keep the pointer off the views: a hovered item shows a tooltip.
    ( for i in 1 2 3 4 5 6 7 8 9 10; do sleep 1; xdotool mousemove 2 2 2>/dev/null || true; done ) &
    name=$(basename "{{FILE}}" .rrd)
    rerun --renderer vulkan --window-size 1600x1000 --new --screenshot-to "{{OUT}}/$name.png" "{{FILE}}" >/dev/null 2>&1 || [ $? -eq 102 ]
    wait $!
    echo "wrote {{OUT}}/$name.png"
