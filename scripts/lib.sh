# Shared by scripts/demo, scripts/test, scripts/bench and scripts/fuzz: install what glide
# needs on Debian 12 (only what is missing), then configure and build incrementally.
# Sourced, not run.

GLIDE_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# ccache hits across clones in other folders (CI builds a fresh clone).
export CCACHE_BASEDIR="$GLIDE_ROOT"
export CCACHE_NOHASHDIR=true

# Debian 12 packages glide builds and tests with (docs/install.md explains each).
GLIDE_PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config git python3
  libeigen3-dev libpcl-dev libcgal-dev libtbb-dev libembree-dev libsvm-dev libhwy-dev
  libopencv-dev
  libcli11-dev nlohmann-json3-dev libyaml-cpp-dev libspdlog-dev libfmt-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  chromium
)

glide_log() { printf '[glide] %s\n' "$*" >&2; }

glide_install_packages() {
  local missing=() pkg
  # Node.js with npm, for plotly.js: Debian's nodejs + npm unless a node with npm is there.
  command -v npm >/dev/null 2>&1 || missing+=(nodejs npm)
  for pkg in "${GLIDE_PACKAGES[@]}" "$@"; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed'; then
      missing+=("$pkg")
    fi
  done
  if [ ${#missing[@]} -eq 0 ]; then
    return 0
  fi
  glide_log "installing ${#missing[@]} Debian packages: ${missing[*]}"
  local sudo=""
  if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

# plotly.js for the HTML reports, pinned by package.json and package-lock.json.
glide_install_js() {
  if [ -f "$GLIDE_ROOT/node_modules/plotly.js-dist-min/plotly.min.js" ]; then
    return 0
  fi
  if [ -f "$GLIDE_ROOT/package-lock.json" ]; then
    glide_log "installing plotly.js (npm ci)"
    (cd "$GLIDE_ROOT" && npm ci --no-audit --no-fund --silent)
  fi
}

# glide_build <build-dir> [cmake args...]: configure once, then build incrementally.
glide_build() {
  local dir=$1
  shift
  if [ ! -f "$dir/build.ninja" ]; then
    cmake -S "$GLIDE_ROOT" -B "$dir" -G Ninja "$@" >/dev/null
  fi
  cmake --build "$dir" -j "$(nproc)"
}

glide_setup() {
  glide_install_packages "$@"
  glide_install_js
}
