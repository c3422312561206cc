# Greetings and farewells. Format: see docs/DATA.md ("Gesture library"). Positions are the palm
# centre in the torso frame (x forward, y left, z up, metres), authored for the right arm; the
# left variant of handedness [right, left] is the mirror image. {t} in an example is a trigger.
classes:
  - name: wave_hello
    category: greeting
    family: greeting
    description: Open hand raised beside the head, palm to the listener, waving side to side.
    meanings: [hello, greeting someone, catching someone's attention]
    triggers: [hello, hi, hey there, good morning, good afternoon]
    examples:
      - "{t}, it's so nice to see you again!"
      - "{t} everyone, welcome to the {place}."
      - "Oh, {t}! I didn't expect you at the {place} {time}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.14, -0.30, 0.44], palm: fwd, fingers: up_out, hand: open}}
      b: {right: {pos: [0.16, -0.20, 0.46], palm: fwd, fingers: up_in, hand: open}}
    stroke: [a, b]
    repeat: [2, 3]
    segment_s: 0.26
    hold: [0.1, 0.3]

  - name: hi_raise_palm
    category: greeting
    family: greeting
    description: A single raised open palm, held briefly, as a quiet hello.
    meanings: [hi, acknowledging someone, hello from a distance]
    triggers: [hiya, howdy, greetings, hey]
    examples:
      - "{t}, {person}! Long time no see."
      - "{t}! Come and sit with us at the {place}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.20, -0.24, 0.40], palm: fwd, fingers: up, hand: open}}
    stroke: [a]
    hold: [0.4, 0.8]

  - name: wave_both_hands
    category: greeting
    family: greeting
    description: Both open hands raised high and waving, an enthusiastic hello.
    meanings: [enthusiastic greeting, hello to a crowd, here I am]
    triggers: [hello everyone, hi everybody, hello all, over here]
    examples:
      - "{t}! I'm so happy you all came to the {place}."
      - "{t}, can you all see me from the back?"
    handedness: [both]
    emotion: happy
    poses:
      a: {both: {pos: [0.13, -0.30, 0.46], palm: fwd, fingers: up_out, hand: open}}
      b: {both: {pos: [0.15, -0.22, 0.48], palm: fwd, fingers: up_in, hand: open}}
    stroke: [a, b]
    repeat: [2, 3]
    segment_s: 0.26

  - name: handshake_offer
    category: greeting
    family: greeting
    description: Right hand extended forward at waist height, palm to the side, offering a handshake.
    meanings: [pleased to meet you, making a deal, formal greeting]
    triggers: [nice to meet you, pleased to meet you, it's a deal, good to meet you]
    examples:
      - "{t:nice to meet you|pleased to meet you|good to meet you}, I'm the assistant here at the {place}."
      - "Well then, {t:it's a deal}. Let's start {time}."
    handedness: [right]
    poses:
      a: {right: {pos: [0.40, -0.13, 0.06], palm: in, fingers: fwd, hand: soft}}
      b: {right: {pos: [0.40, -0.13, 0.02], palm: in, fingers: fwd, hand: soft}}
    stroke: [a, b, a]
    segment_s: 0.25
    hold: [0.3, 0.6]

  - name: wave_goodbye
    category: greeting
    family: farewell
    description: Hand raised to shoulder height, palm forward, waving slowly.
    meanings: [goodbye, see you, parting]
    triggers: [goodbye, bye, bye bye, farewell]
    examples:
      - "Alright, {t} and take care on the way to the {place}."
      - "It was lovely talking to you, {t}!"
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.22, -0.30, 0.32], palm: fwd, fingers: up_out, hand: open}}
      b: {right: {pos: [0.24, -0.20, 0.34], palm: fwd, fingers: up_in, hand: open}}
    stroke: [a, b]
    repeat: [2, 3]
    segment_s: 0.34

  - name: goodbye_flap
    category: greeting
    family: farewell
    description: Raised hand with the fingers folding and opening, a small playful goodbye.
    meanings: [bye for now, see you soon, playful farewell]
    triggers: [see you soon, see you later, later, catch you later]
    examples:
      - "Okay, {t}! Don't forget your {thing}."
      - "I have to run to the {place}, {t}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.22, -0.24, 0.38], palm: fwd, fingers: up, hand: open}}
      b: {right: {pos: [0.22, -0.24, 0.38], palm: fwd, fingers: up, hand: claw}}
    stroke: [a, b]
    repeat: [2, 3]
    segment_s: 0.22

  - name: see_you_flick
    category: greeting
    family: farewell
    description: Two fingers at the brow flicked outward, a casual see-you salute.
    meanings: [see you around, casual goodbye, take it easy]
    triggers: [see you around, see ya, take care, until next time]
    examples:
      - "Well, {t}, and good luck with the {thing}."
      - "{t}, I'll be at the {place} {time}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.18, -0.16, 0.46], palm: fwd, fingers: up_in, hand: victory}}
      b: {right: {pos: [0.30, -0.30, 0.46], palm: fwd, fingers: up_out, hand: victory}}
    stroke: [a, b]
    segment_s: 0.3
