# Shared by scripts/demo.sh and scripts/test.sh: installs missing Debian/Ubuntu packages as root
# or through sudo, saying what and why, and points the Vulkan loader at lavapipe when asked.

# ensure_packages PURPOSE PKG...: installs each PKG that dpkg does not have.
ensure_packages() {
    local purpose=$1; shift
    local missing=()
    for pkg in "$@"; do
        dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
    done
    [ ${#missing[@]} -eq 0 ] && return 0
    if ! command -v apt-get >/dev/null 2>&1; then
        echo "volslice: $purpose needs ${missing[*]}, and this is not a Debian/Ubuntu machine: install them by hand." >&2
        exit 1
    fi
    local sudo=""
    if [ "$(id -u)" -ne 0 ]; then
        if command -v sudo >/dev/null 2>&1; then
            sudo="sudo"
        else
            echo "volslice: $purpose needs ${missing[*]}; run as root or install sudo." >&2
            exit 1
        fi
    fi
    echo "volslice: installing ${missing[*]} for $purpose (${sudo:-as root})" >&2
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get update -qq
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
}

ensure_cargo() {
    if ! command -v cargo >/dev/null 2>&1; then
        echo "volslice: cargo is not on PATH; install Rust (rustup) first." >&2
        exit 1
    fi
}

# The C++ compiler glslang's build needs.
ensure_build_tools() {
    command -v c++ >/dev/null 2>&1 || ensure_packages "building glslang" g++
}

# Pins the Vulkan loader to lavapipe, the CPU driver the tests' thresholds were measured on.
use_lavapipe() {
    local icd
    for icd in /usr/share/vulkan/icd.d/lvp_icd.*.json; do
        if [ -f "$icd" ]; then
            export VK_DRIVER_FILES="$icd" VK_ICD_FILENAMES="$icd"
            return 0
        fi
    done
    echo "volslice: lavapipe's ICD (mesa-vulkan-drivers) is not installed" >&2
    exit 1
}

# A venv for the Python bindings at $1 (made once, kept), with pip able to build them.
ensure_python_venv() {
    local venv=$1
    if [ ! -x "$venv/bin/python" ]; then
        command -v python3 >/dev/null 2>&1 || ensure_packages "the Python bindings" python3
        if ! python3 -m venv "$venv" 2>/dev/null; then
            ensure_packages "the Python bindings' venv" python3-venv
            rm -rf "$venv" && python3 -m venv "$venv"
        fi
    fi
}
