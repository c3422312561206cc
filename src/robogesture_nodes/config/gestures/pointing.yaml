# Deictic gestures: pointing at directions, places, the listener and oneself.
classes:
  - name: point_forward
    category: pointing
    family: point_there
    description: Index finger pointing straight ahead at a place or object over there.
    meanings: [there, that one, over there]
    triggers: [over there, that one, right there, just there]
    examples:
      - "The {thing} you want is {t:over there|right there|just there}, next to the door."
      - "Look, {t:over there}! That's the {place} I told you about."
      - "I'd like {t:that one}, please."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.42, -0.17, 0.27], palm: down, fingers: fwd, hand: point}}
    stroke: [a]
    hold: [0.4, 0.8]

  - name: point_far
    category: pointing
    family: point_there
    description: Arm raised forward and up, index pointing to something far away.
    meanings: [far away, in the distance, beyond]
    triggers: [far away, in the distance, way over there, far off]
    examples:
      - "The {place} is {t:far away|far off}, past the river."
      - "You can see the mountains {t:in the distance} on a clear day."
      - "The {place} is {t:way over there}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.40, -0.22, 0.44], palm: down_fwd, fingers: fwd_up, hand: point}}
    stroke: [a]
    hold: [0.5, 0.9]

  - name: point_listener
    category: pointing
    family: point_listener
    description: Index pointing at the listener at chest height.
    meanings: [you, your turn, I mean you]
    triggers: [you, yours, your turn, you yourself]
    examples:
      - "And {t:you} should try the {thing} first."
      - "I think {t:you} would love the {place}."
      - "Now it's {t:your turn}."
      - "Is this {thing} {t:yours}?"
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.36, -0.12, 0.17], palm: down, fingers: fwd, hand: point}}
    stroke: [a]
    hold: [0.3, 0.6]

  - name: point_self
    category: pointing
    family: point_self
    description: Index finger held across the chest and tapped towards it, pointing at oneself.
    meanings: [me, myself, I personally]
    triggers: [me, myself, i personally, mine]
    examples:
      - "Honestly, {t:i personally} would pick the {thing}."
      - "Ask {t:me} if you get lost in the {place}."
      - "That {thing} is {t:mine}."
      - "I made it {t:myself}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.21, -0.12, 0.22], palm: back, fingers: in, hand: point}}
      b: {right: {pos: [0.17, -0.12, 0.22], palm: back, fingers: in, hand: point}}
    stroke: [a, b]
    segment_s: 0.25
    hold: [0.3, 0.6]

  - name: point_we
    category: pointing
    family: point_we
    description: Open palm sweeping from the listener back towards oneself, including both.
    meanings: [we, us, the two of us]
    triggers: [we, us, ourselves, our team]
    examples:
      - "{t:we} should visit the {place} {time}."
      - "I think {t:we} can fix the {thing} together."
      - "Come with {t:us} to the {place}."
      - "We did it {t:ourselves}."
      - "{t:our team} won the {thing}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.36, -0.20, 0.12], palm: up, fingers: fwd_out, hand: flat}}
      b: {right: {pos: [0.26, -0.09, 0.14], palm: up, fingers: fwd_in, hand: flat}}
    stroke: [a, b]
    segment_s: 0.4

  - name: point_left
    category: pointing
    family: point_left
    description: Left arm extended to the robot's left side, index pointing left.
    meanings: [to the left, on that side, left-hand side]
    triggers: [on the left, to the left, left side, turn left]
    examples:
      - "The {place} is {t:on the left|to the left}, just after the bakery."
      - "You'll find the {thing} {t:on the left|to the left}."
      - "At the corner, {t:turn left}."
      - "It's on the {t:left side} of the street."
    handedness: [left]
    poses:
      a: {left: {pos: [0.26, 0.46, 0.26], palm: down, fingers: left, hand: point}}
    stroke: [a]
    hold: [0.4, 0.8]

  - name: point_right
    category: pointing
    family: point_right
    description: Right arm extended to the robot's right side, index pointing right.
    meanings: [to the right, on this side, right-hand side]
    triggers: [on the right, to the right, right side, turn right]
    examples:
      - "The {place} is {t:on the right|to the right}, behind the big tree."
      - "Put the {thing} {t:on the right|to the right}, please."
      - "At the lights, {t:turn right}."
      - "It's on the {t:right side} of the road."
    handedness: [right]
    poses:
      a: {right: {pos: [0.26, -0.46, 0.26], palm: down, fingers: right, hand: point}}
    stroke: [a]
    hold: [0.4, 0.8]

  - name: point_up
    category: pointing
    family: point_up
    description: Index finger pointing straight up, hand raised above the shoulder.
    meanings: [up, upstairs, above, the sky]
    triggers: [upstairs, up there, above us, the sky]
    examples:
      - "The {place} is {t:upstairs|up there}, on the second floor."
      - "Look at {t:the sky}, it's full of stars tonight."
      - "The birds are {t:above us}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.16, -0.22, 0.62], palm: in, fingers: up, hand: point}}
    stroke: [a]
    hold: [0.4, 0.8]

  - name: point_down
    category: pointing
    family: point_down
    description: Index finger pointing down towards the floor in front.
    meanings: [down, downstairs, below, the ground]
    triggers: [downstairs, down below, on the floor, the ground]
    examples:
      - "The {thing} is {t:downstairs}, near the entrance."
      - "Careful, the {thing} fell {t:on the floor}."
      - "The kitchen is {t:down below}."
      - "Don't put it on {t:the ground}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.30, -0.17, 0.00], palm: in, fingers: down_fwd, hand: point}}
    stroke: [a]
    hold: [0.4, 0.8]

  - name: point_here
    category: pointing
    family: point_here
    description: Index tapping down twice at a spot right in front, meaning this place.
    meanings: [here, this place, right now, at this spot]
    triggers: [right here, here, this place, this spot]
    examples:
      - "We will meet {t:right here|here} {time}."
      - "Please leave the {thing} {t:right here|here}."
      - "I love {t:this place}."
      - "Put it on {t:this spot}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.30, -0.14, 0.08], palm: in, fingers: down_fwd, hand: point}}
      b: {right: {pos: [0.31, -0.14, 0.03], palm: in, fingers: down_fwd, hand: point}}
    stroke: [a, b]
    repeat: [1, 2]
    segment_s: 0.22

  - name: point_behind
    category: pointing
    family: point_behind
    description: Fist beside the shoulder with the thumb pointing back over the shoulder.
    meanings: [behind, back there, the way we came]
    triggers: [behind me, back there, behind us, the way we came]
    examples:
      - "The {place} is {t:behind us|back there}, we passed it ten minutes ago."
      - "I left my {thing} {t:back there}."
      - "The {place} is {t:behind me}."
      - "Let's go back {t:the way we came}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.20, -0.20, 0.30], palm: down_in, fingers: in_up, hand: thumb_up}}
    stroke: [a]
    hold: [0.4, 0.7]

  - name: point_around
    category: pointing
    family: point_around
    description: Index sweeping in an arc from the right side across the front, meaning all around.
    meanings: [everywhere, all around, in every direction]
    triggers: [everywhere, all around, around us, all over the place]
    examples:
      - "There were {thing}s {t:everywhere|all around|all over the place}."
      - "You can find good food {t:everywhere|all around|all over the place} in this city."
      - "Look at the lights {t:around us}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.34, -0.36, 0.26], palm: down, fingers: fwd_out, hand: point}}
      b: {right: {pos: [0.40, -0.14, 0.28], palm: down, fingers: fwd, hand: point}}
      c: {right: {pos: [0.34, 0.04, 0.26], palm: down, fingers: fwd_in, hand: point}}
    stroke: [a, b, c]
    segment_s: 0.35

  - name: this_way
    category: pointing
    family: this_way
    description: Flat vertical hand swinging out to the side to show a direction to walk.
    meanings: [this way, follow me, the path goes here]
    triggers: [this way, follow me, come this way, that way]
    examples:
      - "{t}, the {place} is just around the corner."
      - "Please, {t:this way|follow me|come this way}, and mind the step."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.28, -0.14, 0.12], palm: in, fingers: fwd, hand: flat}}
      b: {right: {pos: [0.30, -0.40, 0.14], palm: fwd_in, fingers: fwd_out, hand: flat}}
    stroke: [a, b]
    segment_s: 0.4

  - name: look_eyes
    category: pointing
    family: look
    description: Index starts beside the eye, then points forward at what to look at.
    meanings: [look, watch, see for yourself]
    triggers: [look, watch this, see for yourself, take a look]
    examples:
      - "{t:look|watch this|take a look}, the {thing} is moving!"
      - "Just {t:look|take a look} at the {place} from up here."
      - "Go to the {place} and {t:see for yourself}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.20, -0.16, 0.44], palm: in, fingers: up, hand: point}}
      b: {right: {pos: [0.40, -0.16, 0.36], palm: down, fingers: fwd, hand: point}}
    stroke: [a, b]
    segment_s: 0.35

  - name: listen_ear
    category: pointing
    family: listen
    description: Cupped hand raised beside the ear, as if to hear better.
    meanings: [listen, I can't hear you, hear this]
    triggers: [listen, can you hear, i can't hear, hear that]
    examples:
      - "{t:listen|hear that}, there's music coming from the {place}."
      - "Sorry, {t:i can't hear} you over the noise."
      - "{t:can you hear} the music from the {place}?"
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.08, -0.22, 0.44], palm: fwd, fingers: up, hand: cup}}
    stroke: [a]
    hold: [0.5, 0.9]

  - name: point_you_all
    category: pointing
    family: point_you_all
    description: Open palm up sweeping across the audience in front.
    meanings: [all of you, everyone here, the audience]
    triggers: [all of you, everyone here, everybody, you all]
    examples:
      - "Thank you, {t:all of you|everyone here|everybody}, for coming to the {place}."
      - "I brought a {thing} for {t:all of you|everybody|you all}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.36, -0.34, 0.16], palm: up, fingers: fwd_out, hand: flat}}
      b: {right: {pos: [0.40, -0.06, 0.18], palm: up, fingers: fwd, hand: flat}}
    stroke: [a, b]
    segment_s: 0.45

  - name: point_both_sides
    category: pointing
    family: point_both_sides
    description: Both arms out to the sides, index fingers pointing left and right.
    meanings: [both sides, either way, left and right]
    triggers: [both sides, either way, left and right, on both ends]
    examples:
      - "There are doors on {t:both sides} of the {place}."
      - "It works {t:either way}."
      - "Look {t:left and right} before you cross."
      - "There are shops {t:on both ends} of the street."
    handedness: [both]
    poses:
      a: {both: {pos: [0.24, -0.44, 0.24], palm: down, fingers: out, hand: point}}
    stroke: [a]
    hold: [0.4, 0.7]
