# The simulated towns the camera path's models train on, sourced by
# scripts/train-vocab.sh and scripts/train-image.sh so both see the same
# sessions (each rendered once into WORK, reused when it is there). No
# benchmark or validation town uses these world seeds.
camera_town_gen() {
  local out=$1
  shift
  [ -f "$out/poses.txt" ] || build/tools/cairn-sim generate --out "$out" "$@" --threads 2
}
# Generated streets, world seed 77, driven three times (a view every 10 m)
# under day, dusk and overcast light: WORK/train0..2. About 4 minutes.
render_vocab_town() {
  local T=(--generate-route 2500 --seed 77 --preset hdl64 --every-m 10 --camera)
  camera_town_gen "$1/train0" "${T[@]}" --session-index 0 --lighting day
  camera_town_gen "$1/train1" "${T[@]}" --session-index 1 --lighting dusk --start-m 5
  camera_town_gen "$1/train2" "${T[@]}" --session-index 2 --lighting overcast --start-m 3
}
# Bent streets, world seed 79, a view every 5 m: the day drive with a rear
# camera, the dusk drive the other way, then overcast: WORK/t79a..c. About 21 minutes.
render_bent_town() {
  local B=(--generate-route 2500 --seed 79 --bend-deg 15 --every-m 5 --camera)
  camera_town_gen "$1/t79a" "${B[@]}" --preset hdl64 --session-index 0 --lighting day --camera-rear
  camera_town_gen "$1/t79b" "${B[@]}" --preset os1-64 --session-index 1 --lighting dusk --start-m 2 --reverse
  camera_town_gen "$1/t79c" "${B[@]}" --preset hdl64 --session-index 2 --lighting overcast --start-m 3
}
