#!/usr/bin/env bash
# Hand models and reference data for the keypoint detector (called by scripts/setup.sh; safe to
# re-run, fast when everything is cached).
#
#   1. $cache/venv-mediapipe: PyPI `mediapipe==0.10.21`, the last release that ships the .tflite
#      files (Apache-2.0) and MediaPipe's own Python Hands solution, the reference of the parity
#      test and the benchmark.
#   2. The four .tflite files (palm detection lite/full, hand landmark lite/full) are checked
#      against pinned sha256 sums, then converted to ONNX with tf2onnx in $cache/venv-convert
#      (tensorflow-cpu, ~1.3 GB, only created when a conversion is needed). Each converted model
#      is checked numerically against the TFLite interpreter on random inputs before it is kept.
#      The converted files are cached in $cache/models/hands/<tflite sha256 prefix>/ with a
#      sha256 manifest; a cached file whose sum does not match is converted again.
#   3. Real photographs of hands: Debian's `opencv-doc` (OpenCV's tutorial images), unpacked in
#      $cache/opencv-doc; the photos the parity test uses are checked against pinned sums
#      (tests/data/hand_photos.sha256).
#
# Writes $cache/hands.env (sourced by .env.sh): FF_HAND_MODELS, FF_MEDIAPIPE_PYTHON,
# FF_HAND_PHOTOS. Nothing is downloaded at run time.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cache="${FF_CACHE_DIR:-$HOME/.cache/feelforce}"
mkdir -p "$cache"
log() { printf '\033[1m[hand-models]\033[0m %s\n' "$*"; }
die() { printf 'hand-models: %s\n' "$*" >&2; exit 1; }

# ---------------------------------------------------------------- 1. MediaPipe (reference + tflite)
mp_venv="$cache/venv-mediapipe"
mp_pin="mediapipe==0.10.21"
if [ ! -x "$mp_venv/bin/python" ] || [ "$(cat "$mp_venv/.feelforce-pin" 2>/dev/null)" != "$mp_pin" ]; then
    log "creating $mp_venv with $mp_pin"
    rm -rf "$mp_venv"
    python3 -m venv "$mp_venv"
    PIP_CACHE_DIR="$cache/pip" "$mp_venv/bin/pip" install -q --disable-pip-version-check "$mp_pin"
    printf '%s' "$mp_pin" > "$mp_venv/.feelforce-pin"
fi
mp_mod="$("$mp_venv/bin/python" -c 'import mediapipe, os; print(os.path.dirname(mediapipe.__file__))' 2>/dev/null)/modules" \
    || die "the mediapipe venv at $mp_venv is broken: rm -rf $mp_venv and re-run scripts/setup.sh"

# name  path-in-wheel  sha256 of the .tflite
models=(
    "palm_detection_full palm_detection/palm_detection_full.tflite 1b14e9422c6ad006cde6581a46c8b90dd573c07ab7f3934b5589e7cea3f89a54"
    "palm_detection_lite palm_detection/palm_detection_lite.tflite e9a4aaddf90dda56a87235303cf00e4c2d3fb28725f68fd88772997dac905c18"
    "hand_landmark_full hand_landmark/hand_landmark_full.tflite 11c272b891e1a99ab034208e23937a8008388cf11ed2a9d776ed3d01d0ba00e3"
    "hand_landmark_lite hand_landmark/hand_landmark_lite.tflite 048edd3645c9bf7397d19a9f6e3a42957d6e414c9bea6598030a2e9b624156e6"
)
key=""
for m in "${models[@]}"; do
    read -r name rel sum <<<"$m"
    got="$(sha256sum "$mp_mod/$rel" | cut -d' ' -f1)"
    [ "$got" = "$sum" ] || die "$mp_mod/$rel has sha256 $got, expected $sum (a different mediapipe wheel?)"
    key="$key${sum:0:8}"
done
out="$cache/models/hands/$(printf '%s' "$key" | sha256sum | cut -c1-16)"
manifest="$out/SHA256SUMS"

cached_ok() {
    [ -f "$manifest" ] || return 1
    (cd "$out" && sha256sum --quiet -c SHA256SUMS >/dev/null 2>&1) || return 1
    for m in "${models[@]}"; do
        read -r name _ <<<"$m"
        [ -f "$out/$name.onnx" ] || return 1
    done
}

# ---------------------------------------------------------------- 2. conversion
if cached_ok; then
    log "ONNX hand models cached in $out"
else
    conv_venv="$cache/venv-convert"
    conv_pins=("tensorflow-cpu==2.15.1" "tf2onnx==1.16.1" "onnx==1.15.0" "onnxruntime==1.20.1" "numpy<2")
    want="$(printf '%s\n' "${conv_pins[@]}")"
    if [ ! -x "$conv_venv/bin/python" ] || [ "$(cat "$conv_venv/.feelforce-pins" 2>/dev/null)" != "$want" ]; then
        log "creating $conv_venv (tensorflow-cpu + tf2onnx, for the one-time conversion)"
        rm -rf "$conv_venv"
        python3 -m venv "$conv_venv"
        PIP_CACHE_DIR="$cache/pip" "$conv_venv/bin/pip" install -q --disable-pip-version-check "${conv_pins[@]}"
        printf '%s' "$want" > "$conv_venv/.feelforce-pins"
    fi
    tmp="$out.tmp"
    rm -rf "$tmp"
    mkdir -p "$tmp"
    for m in "${models[@]}"; do
        read -r name rel _ <<<"$m"
        log "converting $name.tflite -> ONNX"
        TF_CPP_MIN_LOG_LEVEL=3 "$conv_venv/bin/python" -m tf2onnx.convert --tflite "$mp_mod/$rel" \
            --output "$tmp/$name.onnx" --opset 13 >"$tmp/$name.log" 2>&1 \
            || { tail -n 20 "$tmp/$name.log" >&2; die "tf2onnx failed on $name (log above)"; }
    done
    # The ONNX files must compute what the TFLite files compute.
    TF_CPP_MIN_LOG_LEVEL=3 "$conv_venv/bin/python" "$root/scripts/check_converted.py" "$mp_mod" "$tmp" \
        || die "converted hand models differ from the TFLite originals (see above)"
    (cd "$tmp" && rm -f ./*.log && sha256sum ./*.onnx > SHA256SUMS)
    rm -rf "$out"
    mv "$tmp" "$out"
    log "ONNX hand models in $out"
fi

# ---------------------------------------------------------------- 3. real hand photos
doc="$cache/opencv-doc"
html="$doc/usr/share/doc/opencv-doc/opencv4/html"
sums="$root/tests/data/hand_photos.sha256"
photos_ok() { [ -d "$html" ] && (cd "$html" && sha256sum --quiet -c "$sums" >/dev/null 2>&1); }
if ! photos_ok; then
    log "fetching Debian's opencv-doc (OpenCV tutorial photos, the parity test's real hands)"
    dl="$(mktemp -d)"
    if ! (cd "$dl" && apt-get download opencv-doc >/dev/null 2>&1); then
        SUDO=""
        [ "$(id -u)" -eq 0 ] || SUDO="sudo"
        $SUDO apt-get update -qq
        (cd "$dl" && apt-get download opencv-doc >/dev/null 2>&1) \
            || die "apt-get download opencv-doc failed (is a Debian mirror reachable?)"
    fi
    rm -rf "$doc"
    dpkg -x "$dl"/opencv-doc_*.deb "$doc"
    rm -rf "$dl"
    photos_ok || { (cd "$html" && sha256sum -c "$sums" | grep -v ': OK$') >&2 || true; die "opencv-doc photos differ from tests/data/hand_photos.sha256"; }
fi
log "hand photos in $html"

cat > "$cache/hands.env" <<ENV
# written by scripts/hand-models.sh
export FF_HAND_MODELS="$out"
export FF_MEDIAPIPE_PYTHON="$mp_venv/bin/python"
export FF_HAND_PHOTOS="$html"
ENV
