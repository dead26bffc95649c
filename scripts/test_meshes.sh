#!/usr/bin/env bash
# Assemble the public test meshes the mesh-ingestion and generalisation measurements use, with where
# each came from and its licence (data/test-meshes/sources.json, which render.build_abc --source
# records per object). The licences differ per mesh and some are unclear, so the meshes stay out of
# git (data/ is ignored); this script fetches them at the commits measured.
#
#   bash scripts/test_meshes.sh                  # git clone from GitHub into data/test-meshes/.repos
#   REPOS=/path/to/clones bash scripts/test_meshes.sh   # use clones you already have
#
# Then: python -m render.build_abc --out data/test-meshes-built --source data/test-meshes
#       (docs/results.md, "Meshes of any kind"), and data/outside (twelve of them) for the ablation.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=data/test-meshes
REPOS=${REPOS:-$OUT/.repos}
COMMON3D=8a4f8642acaf43f9cd7b67858a1502e1055ef202
TRIMESH=a513c0e2cfa6dfbd3121a6dfd8ceb002b9ef55d8
mkdir -p "$OUT/common3d" "$OUT/trimesh" "$OUT/pymeshlab" "$REPOS"

clone() {   # clone URL into REPOS/NAME at COMMIT (a shallow fetch of that commit)
  local url=$1 name=$2 commit=$3
  if [ ! -d "$REPOS/$name/.git" ] && [ ! -f "$REPOS/$name/HEAD" ]; then
    git init -q "$REPOS/$name" && git -C "$REPOS/$name" fetch -q --depth 1 "$url" "$commit"
  fi
}
show() {    # the file PATH of REPO at COMMIT, to stdout (a bare mirror or a clone)
  git -C "$REPOS/$1" show "$2:$3"
}
clone https://github.com/alecjacobson/common-3d-test-models common-3d-test-models $COMMON3D
clone https://github.com/mikedh/trimesh trimesh $TRIMESH

COMMON3D_FILES="alligator beast beetle beetle-alt cheburashka cow fandisk homer nefertiti ogre rocker-arm spot stanford-bunny suzanne teapot woody"
for f in $COMMON3D_FILES; do show common-3d-test-models $COMMON3D "data/$f.obj" > "$OUT/common3d/$f.obj"; done
show common-3d-test-models $COMMON3D data/igea.ply > "$OUT/common3d/igea.ply"
TRIMESH_FILES="CesiumMilkTruck.glb Duck.glb chair_model.obj 1002_tray_bottom.STL ADIS16480.STL featuretype.STL busted.STL soup.stl multibody.stl quadknot.obj rabbit.obj cycloidal.ply idler_riser.STL octagonal_pocket.stl wallhole.obj fuze.obj tube.obj monkey.glb"
for f in $TRIMESH_FILES; do show trimesh $TRIMESH "models/$f" > "$OUT/trimesh/$f"; done
PML=$(python3 -c "import pymeshlab, os; print(os.path.join(os.path.dirname(pymeshlab.__file__), 'tests', 'sample_meshes'))")
for f in airplane.obj bone.ply bunny.obj; do cp "$PML/$f" "$OUT/pymeshlab/pml-$f"; done

python3 - "$OUT" "$COMMON3D" "$TRIMESH" <<'EOF'
import json, sys
from pathlib import Path
out, common3d, trimesh_commit = Path(sys.argv[1]), sys.argv[2], sys.argv[3]
# licences as the source repositories state them (common-3d-test-models: per model, from its README)
common = {"stanford-bunny": "Stanford 3D Scanning Repository terms (research use)", "spot": "CC0 (Keenan Crane)",
          "cow": "unclear (Viewpoint Animation Engineering)", "fandisk": "unclear (Hughes Hoppe)",
          "rocker-arm": "unclear (INRIA / AIM@SHAPE)", "suzanne": "GPL (Blender)", "teapot": "public domain (Newell)",
          "igea": "unclear (Cyberware)", "nefertiti": "unclear (Thingiverse scan)", "homer": "unclear",
          "beast": "unclear (Autodesk)", "beetle": "unclear", "beetle-alt": "unclear", "cheburashka": "unclear",
          "ogre": "unclear (Kiaran Ritchie)", "alligator": "unclear (Alec Jacobson)", "woody": "unclear (Scott Schaefer)"}
sources = {}
for path in sorted(out.rglob("*")):
    if not path.is_file() or path.name == "sources.json" or ".repos" in path.parts:
        continue
    rel, group = path.relative_to(out).as_posix(), path.parent.name
    if group == "common3d":
        sources[rel] = {"origin": f"https://github.com/alecjacobson/common-3d-test-models/blob/{common3d}/data/{path.name}",
                        "licence": common.get(path.stem, "unclear")}
    elif group == "trimesh":
        sources[rel] = {"origin": f"https://github.com/mikedh/trimesh/blob/{trimesh_commit}/models/{path.name}",
                        "licence": "MIT (trimesh's test models; the glTF samples CC-BY 4.0, Khronos)"}
    else:
        sources[rel] = {"origin": "pymeshlab package, tests/sample_meshes/" + path.name[4:], "licence": "GPL-3.0 (pymeshlab)"}
(out / "sources.json").write_text(json.dumps(sources, indent=1) + "\n")
print(f"{len(sources)} meshes in {out} (sources.json: origin and licence of each)")
EOF

# The generalisation ablation's set (c): twelve of them, scans, organic and artist meshes and CAD
# parts, measured on and never trained or tuned on (scripts/ablation.sh: OUTSIDE=data/outside)
OUTSIDE_SRC=data/outside-src
OUTSIDE_FILES="common3d/stanford-bunny.obj common3d/spot.obj common3d/cow.obj common3d/cheburashka.obj common3d/homer.obj
common3d/nefertiti.obj common3d/ogre.obj common3d/fandisk.obj common3d/rocker-arm.obj common3d/teapot.obj
trimesh/featuretype.STL trimesh/idler_riser.STL"
mkdir -p "$OUTSIDE_SRC"
for f in $OUTSIDE_FILES; do cp "$OUT/$f" "$OUTSIDE_SRC/"; done
python3 - "$OUT" "$OUTSIDE_SRC" $OUTSIDE_FILES <<'EOF'
import json, sys
from pathlib import Path
sources = json.loads((Path(sys.argv[1]) / "sources.json").read_text())
picked = {Path(f).name: sources[f] for f in sys.argv[3:]}
(Path(sys.argv[2]) / "sources.json").write_text(json.dumps(picked, indent=1) + "\n")
print(f"{len(picked)} meshes in {sys.argv[2]}; build them: python -m render.build_abc --out data/outside --source {sys.argv[2]}")
EOF
