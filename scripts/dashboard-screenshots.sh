#!/usr/bin/env bash
# Makes the README's dashboard screenshots (docs/img/dashboard-{list,job,view}.png): runs
# the browser test, which uploads a cloud through the page in headless Chromium and, with
# LGSF_SCREENSHOTS_DIR set, saves what it sees. Needs Debian's chromium and chromium-driver.
set -euo pipefail
cd "$(dirname "$0")/.."
export LGSF_SCREENSHOTS_DIR="$PWD/docs/img"
export LGSF_REQUIRE_BACKENDS=1
cargo test --locked -p lgsf --test serve_dashboard -- --nocapture
ls -l "$LGSF_SCREENSHOTS_DIR"/dashboard-*.png
