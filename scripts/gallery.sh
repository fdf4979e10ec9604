#!/usr/bin/env bash
# Renders the gallery of docs/gallery/ from the scans in ../shared/data (BSD-3 MRI templates
# only: the CT's GPL-2 licence keeps it out of the repository, renders included). Each image's
# command is printed before it runs. Usage: bash scripts/gallery.sh [DATA_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
ensure_cargo
ensure_build_tools
ensure_packages "the renderer" libvulkan1 mesa-vulkan-drivers
ensure_packages "the viewer's window" xvfb
data="${1:-../shared/data}"
[ -d "$data" ] || { echo "no scans at $data: give the folder of ../shared/data" >&2; exit 1; }
cargo build --release --locked --quiet
bin=target/release/volslice
mkdir -p docs/gallery
shot() {
    local out="$1"; shift
    echo "+ volslice render $* -o docs/gallery/$out"
    "$bin" render "$@" -o "docs/gallery/$out" --size 640x480 >/dev/null 2>/tmp/gallery.$$.log ||
        { cat /tmp/gallery.$$.log >&2; exit 1; }
}
colin="$data/mri_colin27_hires.nrrd"
mni="$data/mri_mni152_2009a_t1.nrrd"
macaque="$data/mri_macaque_inia19_t1.nrrd"
# Colin 27 (Holmes et al. 1998; MRIcron's 0.5 mm version, BSD-3-Clause), shaded.
shot colin27-shaded.png "$colin" --tf mri --shading --eye 300,-210,170 --up 0,0,1
# The MNI ICBM152 2009a template (Fonov et al. 2011, McConnell Brain Imaging Centre), cut by a
# clip plane through the middle, shaded.
shot mni152-clipped.png "$mni" --tf mri --shading --eye 320,-260,200 --up 0,0,1 \
    --clip-plane 0,1,0,0
# Colin 27 as a maximum-intensity projection.
shot colin27-mip.png "$colin" --tf grayscale --blend max --range 0,100 --eye 0,-400,0 --up 0,0,1
# The INIA19 macaque template (Rohlfing et al. 2012), object-aligned under a 16 MiB budget (a third of its 17.7 MB).
shot macaque-object-16mib.png "$macaque" --tf mri --range 0,250 --shading --mode object --budget 16MiB \
    --eye 160,-110,80 --up 0,0,1
# The viewer as a newcomer meets it: Colin 27 shaded, the panel beside the volume, and the
# status line under a cursor on the cortex (a scripted session under Xvfb).
script=/tmp/gallery.$$.script
cat > "$script" <<END
ui on
orbit 35 -10
wait 3
pointer 250 260
wait 3
window-shot docs/gallery/viewer.png
wait 1
quit
END
# A script starts with the panel hidden and its window at --size: 270 more for the panel.
echo "+ volslice view $colin --tf mri --shading --size 790x520 --script (ui on, a pointer, window-shot)"
xvfb-run -a -s "-screen 0 1024x768x24" "$bin" view "$colin" --tf mri --shading --size 790x520 \
    --script "$script" >/dev/null 2>/tmp/gallery.$$.log || { cat /tmp/gallery.$$.log >&2; exit 1; }
rm -f /tmp/gallery.$$.log "$script"
echo "wrote docs/gallery/"
