# Social gestures: conventional acts of politeness and interaction.
classes:
  - name: clap
    category: social
    family: applause
    description: Both hands clapping in front of the chest.
    meanings: [applause, bravo, well done]
    triggers: [bravo, well done, applause, give it up]
    examples:
      - "{t}, the {thing} was wonderful!"
      - "{t} to everyone at the {place}."
    handedness: [both]
    emotion: happy
    poses:
      a: {both: {pos: [0.32, -0.13, 0.20], palm: in, fingers: fwd_up, hand: flat}}
      b: {both: {pos: [0.32, -0.045, 0.20], palm: in, fingers: fwd_up, hand: flat}}
    stroke: [a, b]
    repeat: [3, 4]
    segment_s: 0.15

  - name: applause_overhead
    category: social
    family: applause
    description: Clapping with the hands raised above the head.
    meanings: [congratulations, big applause, hats off]
    triggers: [congratulations, hats off, a big hand, three cheers]
    examples:
      - "{t:congratulations} on the new {thing}!"
      - "{t:hats off} to the team at the {place}!"
      - "{t:a big hand|three cheers} for the team at the {place}!"
    handedness: [both]
    emotion: excited
    poses:
      a: {both: {pos: [0.24, -0.14, 0.50], palm: in, fingers: up, hand: flat}}
      b: {both: {pos: [0.24, -0.055, 0.50], palm: in, fingers: up, hand: flat}}
    stroke: [a, b]
    repeat: [3, 4]
    segment_s: 0.16

  - name: thank_you
    category: social
    family: thanks
    description: Flat hand placed on the chest with a small forward bow.
    meanings: [thank you, grateful, much appreciated]
    triggers: [thank you, thanks, much appreciated, grateful]
    examples:
      - "{t:thank you|thanks} for the lovely {thing}."
      - "{t:thank you|thanks} for showing me the {place}."
      - "Your help was {t:much appreciated}."
      - "I'm so {t:grateful} for the {thing}."
    handedness: [right, left]
    poses:
      a:
        right: {pos: [0.17, -0.07, 0.22], palm: back, fingers: in_up, hand: flat}
        waist: [0.0, 0.0, 0.16]
    stroke: [a]
    hold: [0.5, 0.9]

  - name: please_pray
    category: social
    family: please
    description: Palms pressed together upright in front of the chest, asking kindly.
    meanings: [please, I beg you, pretty please]
    triggers: [please, i beg you, pretty please, would you kindly]
    examples:
      - "{t:please|pretty please}, can I have the {thing}?"
      - "{t:please|would you kindly} take me to the {place}."
      - "{t:i beg you}, don't forget the {thing}."
    handedness: [both]
    poses:
      a: {both: {pos: [0.28, -0.04, 0.24], palm: in, fingers: up, hand: flat}}
      b: {both: {pos: [0.30, -0.04, 0.22], palm: in, fingers: up_fwd, hand: flat}}
    stroke: [a, b]
    hold: [0.4, 0.8]

  - name: bow
    category: social
    family: bow
    description: Torso bowing forward with the hands down at the sides.
    meanings: [bow, respect, an honour]
    triggers: [it's an honor, at your service, my pleasure, with respect]
    examples:
      - "{t}, welcome to the {place}."
      - "{t}, I will prepare the {thing}."
    handedness: [both]
    poses:
      a:
        both: {pos: [0.07, -0.21, -0.06], palm: in, fingers: down, hand: relaxed}
        waist: [0.0, 0.0, 0.42]
    stroke: [a]
    tempo: [0.6, 0.85]
    hold: [0.5, 0.9]

  - name: salute
    category: social
    family: salute
    description: Flat right hand raised to the brow, a military salute.
    meanings: [salute, yes sir, at attention]
    triggers: [salute, yes sir, aye aye, reporting for duty]
    examples:
      - "{t:yes sir|aye aye}! The {thing} is ready."
      - "{t:reporting for duty}, we leave for the {place} {time}."
      - "Let's {t:salute} the team."
    handedness: [right]
    poses:
      a: {right: {pos: [0.18, -0.12, 0.50], palm: down_fwd, fingers: in, hand: flat}}
    stroke: [a]
    tempo: [1.1, 1.4]
    hold: [0.5, 0.9]

  - name: high_five
    category: social
    family: buddy
    description: Open hand raised high and pushed forward for a high five.
    meanings: [high five, nice one, teamwork]
    triggers: [high five, give me five, up top, nice one]
    examples:
      - "{t}, we fixed the {thing}!"
      - "Come on, {t} for the {place}!"
    handedness: [right, left]
    emotion: happy
    poses:
      a: {right: {pos: [0.24, -0.24, 0.46], palm: fwd, fingers: up, hand: open}}
      b: {right: {pos: [0.36, -0.24, 0.50], palm: fwd, fingers: up, hand: open}}
    stroke: [a, b]
    segment_s: 0.22

  - name: fist_bump
    category: social
    family: buddy
    description: Fist pushed forward to bump the listener's fist.
    meanings: [fist bump, respect, well played]
    triggers: [fist bump, respect, well played, pound it]
    examples:
      - "{t}, that {thing} was smart."
      - "{t:respect} for getting us to the {place}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.26, -0.16, 0.16], palm: in, fingers: fwd, hand: fist}}
      b: {right: {pos: [0.42, -0.14, 0.18], palm: in, fingers: fwd, hand: fist}}
    stroke: [a, b]
    segment_s: 0.25

  - name: invite_sit
    category: social
    family: invite
    description: Palm-up hand sweeping down to the side towards a seat.
    meanings: [have a seat, sit down, make yourself comfortable]
    triggers: [have a seat, sit down, take a seat, sit here]
    examples:
      - "{t}, the {thing} will be ready soon."
      - "Please {t} by the window of the {place}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.30, -0.16, 0.20], palm: up, fingers: fwd, hand: soft}}
      b: {right: {pos: [0.32, -0.36, 0.04], palm: up, fingers: fwd_out, hand: open}}
    stroke: [a, b]
    segment_s: 0.45

  - name: after_you
    category: social
    family: invite
    description: Palm-up hand opening out to the side with a slight bow, letting someone go first.
    meanings: [after you, go ahead, be my guest]
    triggers: [after you, go ahead, be my guest, you first]
    examples:
      - "{t}, the {place} is just inside."
      - "{t}, take the first {thing}."
    handedness: [right, left]
    poses:
      a:
        right: {pos: [0.28, -0.12, 0.14], palm: up, fingers: fwd, hand: soft}
        waist: [0.0, 0.0, 0.05]
      b:
        right: {pos: [0.32, -0.36, 0.12], palm: up, fingers: fwd_out, hand: open}
        waist: [0.0, 0.0, 0.12]
    stroke: [a, b]
    segment_s: 0.45

  - name: apologize
    category: social
    family: apology
    description: Hand on the chest with a deeper bow, apologizing.
    meanings: [sorry, I apologize, my apologies]
    triggers: [sorry, i apologize, my apologies, forgive me]
    examples:
      - "{t:sorry|my apologies}, I'm late for the {thing}."
      - "{t}, the {place} was closed."
      - "I'm so {t:sorry} about the {thing}."
    handedness: [right, left]
    emotion: sad
    poses:
      a:
        right: {pos: [0.17, -0.07, 0.22], palm: back, fingers: in_up, hand: flat}
        waist: [0.0, 0.0, 0.3]
    stroke: [a]
    tempo: [0.7, 0.9]
    hold: [0.5, 0.9]

  - name: cheers_toast
    category: social
    family: toast
    description: Hand gripping an invisible glass raised forward for a toast.
    meanings: [cheers, a toast, to your health]
    triggers: [cheers, a toast, to your health, bottoms up]
    examples:
      - "{t:cheers|a toast} to the new {place}!"
      - "{t}, and thanks for the {thing}."
    handedness: [right, left]
    emotion: happy
    poses:
      a: {right: {pos: [0.30, -0.20, 0.24], palm: in, fingers: fwd, hand: grip}}
      b: {right: {pos: [0.36, -0.18, 0.44], palm: in, fingers: fwd_up, hand: grip}}
    stroke: [a, b]
    segment_s: 0.4

  - name: raise_hand_question
    category: social
    family: attention
    description: Arm raised high with an open palm, asking to speak.
    meanings: [I have a question, excuse me, may I speak]
    triggers: [i have a question, excuse me, may i ask, quick question]
    examples:
      - "{t:excuse me}, where is the {place}?"
      - "{t:i have a question|quick question} about the {thing}."
      - "{t:may i ask} where the {place} is?"
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.14, -0.20, 0.64], palm: fwd, fingers: up, hand: flat}}
    stroke: [a]
    hold: [0.6, 1.0]

  - name: promise_heart
    category: social
    family: promise
    description: Right palm laid on the left side of the chest, over the heart, promising.
    meanings: [I promise, I swear, you have my word]
    triggers: [i promise, i swear, you have my word, cross my heart]
    examples:
      - "{t}, I'll bring the {thing} back."
      - "{t:i promise|i swear} to be at the {place} {time}."
    handedness: [right]
    poses:
      a: {right: {pos: [0.17, 0.04, 0.24], palm: back, fingers: in_up, hand: flat}}
    stroke: [a]
    hold: [0.6, 1.0]

  - name: offer_help
    category: social
    family: help
    description: Both palms up held forward with a slight bow, offering help.
    meanings: [can I help, let me help, at your disposal]
    triggers: [can i help, let me help, how can i help, need a hand]
    examples:
      - "{t:can i help|let me help} with the {thing}?"
      - "{t:how can i help} you today?"
      - "Do you {t:need a hand} with the {thing}?"
    handedness: [both]
    poses:
      a:
        both: {pos: [0.32, -0.16, 0.12], palm: up, fingers: fwd, hand: soft}
        waist: [0.0, 0.0, 0.12]
    stroke: [a]
    hold: [0.5, 0.9]
