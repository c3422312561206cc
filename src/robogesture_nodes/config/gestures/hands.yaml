# Hand pose presets of the gesture library, in the BrainCo Revo2 actuated channels, normalized
# 0 = open .. 1 = closed (as the real hand's command): thumb (flexion), thumb_rot (rotation towards
# the palm), index, middle, ring, pinky. robogesture.gestures.hands maps them to the 12 joints per
# hand of config/robot.yaml (distal joints follow the proximal ones through the couplings).
# The Revo2 has no finger abduction, so "crossed fingers" and "victory" spread are approximations.
# Thumb values are chosen so the thumb clears the curled fingers by >= 3 mm on the project's MJCF; its
# thumb cannot reach the index tip without intersecting it (closest ~26 mm), so "ok" and "pinch"
# show a small ring/gap rather than touching tips.
hand_presets:
  open:        {thumb: 0.0,  thumb_rot: 0.0,  index: 0.0,  middle: 0.0,  ring: 0.0,  pinky: 0.0}
  flat:        {thumb: 0.05, thumb_rot: 0.15, index: 0.0,  middle: 0.0,  ring: 0.0,  pinky: 0.0}
  relaxed:     {thumb: 0.2,  thumb_rot: 0.3,  index: 0.22, middle: 0.28, ring: 0.32, pinky: 0.36}
  soft:        {thumb: 0.1,  thumb_rot: 0.2,  index: 0.1,  middle: 0.14, ring: 0.17, pinky: 0.2}
  cup:         {thumb: 0.25, thumb_rot: 0.55, index: 0.42, middle: 0.45, ring: 0.47, pinky: 0.5}
  claw:        {thumb: 0.3,  thumb_rot: 0.4,  index: 0.6,  middle: 0.62, ring: 0.64, pinky: 0.66}
  fist:        {thumb: 0.3,  thumb_rot: 0.25, index: 1.0,  middle: 1.0,  ring: 1.0,  pinky: 1.0}
  point:       {thumb: 0.45, thumb_rot: 0.6,  index: 0.0,  middle: 1.0,  ring: 1.0,  pinky: 1.0}
  hook:        {thumb: 0.3,  thumb_rot: 0.4,  index: 0.65, middle: 1.0,  ring: 1.0,  pinky: 1.0}
  thumb_up:    {thumb: 0.0,  thumb_rot: 0.0,  index: 1.0,  middle: 1.0,  ring: 1.0,  pinky: 1.0}
  ok:          {thumb: 0.4,  thumb_rot: 1.0,  index: 0.2,  middle: 0.05, ring: 0.05, pinky: 0.05}
  pinch:       {thumb: 0.4,  thumb_rot: 1.0,  index: 0.2,  middle: 0.3,  ring: 0.35, pinky: 0.4}
  victory:     {thumb: 0.3,  thumb_rot: 0.4,  index: 0.0,  middle: 0.0,  ring: 1.0,  pinky: 1.0}
  crossed:     {thumb: 0.45, thumb_rot: 0.75, index: 0.1,  middle: 0.22, ring: 1.0,  pinky: 1.0}
  three:       {thumb: 0.5,  thumb_rot: 0.75, index: 0.0,  middle: 0.0,  ring: 0.0,  pinky: 1.0}
  four:        {thumb: 0.5,  thumb_rot: 0.9,  index: 0.0,  middle: 0.0,  ring: 0.0,  pinky: 0.0}
  call_me:     {thumb: 0.0,  thumb_rot: 0.0,  index: 1.0,  middle: 1.0,  ring: 1.0,  pinky: 0.0}
  grip:        {thumb: 0.2,  thumb_rot: 0.55, index: 0.6,  middle: 0.62, ring: 0.64, pinky: 0.66}
  quote:       {thumb: 0.3,  thumb_rot: 0.4,  index: 0.55, middle: 0.55, ring: 1.0,  pinky: 1.0}
