# Affective gestures: emotions shown with the arms, hands and torso.
classes:
  - name: excited
    category: affective
    family: excited
    description: Both fists shaking up and down in front of the chest with excitement.
    meanings: [excited, can't wait, thrilled]
    triggers: [so excited, can't wait, thrilled, amazing]
    examples:
      - "I'm {t:so excited|thrilled} about the {place}!"
      - "This {thing} is {t:amazing}!"
      - "I {t:can't wait} to see the {place}!"
    handedness: [both]
    emotion: excited
    poses:
      a: {both: {pos: [0.28, -0.18, 0.22], palm: in, fingers: fwd, hand: fist}}
      b: {both: {pos: [0.29, -0.19, 0.29], palm: in, fingers: fwd_up, hand: fist}}
    stroke: [a, b]
    repeat: [2, 3]
    segment_s: 0.16

  - name: celebrate
    category: affective
    family: celebrate
    description: Both arms thrown up high in a V with fists, celebrating.
    meanings: [celebration, we did it, triumph]
    triggers: [we did it, hooray, we're champions, let's celebrate]
    examples:
      - "{t}! The {thing} is finished!"
      - "{t}, we made it to the {place}!"
    handedness: [both]
    emotion: excited
    poses:
      a: {both: {pos: [0.14, -0.30, 0.60], palm: in_up, fingers: up_out, hand: fist}}
      b: {both: {pos: [0.16, -0.32, 0.64], palm: in_up, fingers: up_out, hand: fist}}
    stroke: [a, b, a]
    segment_s: 0.25

  - name: fist_pump
    category: affective
    family: celebrate
    description: A fist pulled down sharply from shoulder height, yes!
    meanings: ["yes", nailed it, success]
    triggers: ["yes", nailed it, awesome, got it]
    examples:
      - "{t}! I found the {thing}."
      - "Oh {t:yes}, the {place} is open!"
    handedness: [right, left]
    emotion: excited
    poses:
      a: {right: {pos: [0.24, -0.22, 0.42], palm: in, fingers: up_fwd, hand: fist}}
      b: {right: {pos: [0.26, -0.22, 0.20], palm: in, fingers: fwd_up, hand: fist}}
    stroke: [a, b]
    segment_s: 0.2

  - name: cheer
    category: affective
    family: celebrate
    description: One fist raised overhead, pumping upward while cheering.
    meanings: [cheering, let's go, go team]
    triggers: [let's go, come on, go team, woohoo]
    examples:
      - "{t}, we can win the {thing}!"
      - "{t}, everyone to the {place}!"
    handedness: [right, left]
    emotion: excited
    poses:
      a: {right: {pos: [0.18, -0.24, 0.48], palm: in, fingers: up, hand: fist}}
      b: {right: {pos: [0.14, -0.24, 0.62], palm: in, fingers: up, hand: fist}}
    stroke: [a, b, a, b]
    segment_s: 0.2

  - name: sad
    category: affective
    family: sad
    description: Torso bent slightly forward, both hands hanging low and limp in front.
    meanings: [sad, unfortunately, sorry to hear]
    triggers: [sad, unfortunately, sorry to hear, heartbroken]
    examples:
      - "{t:unfortunately}, the {place} closed down."
      - "I was {t:sad|heartbroken} to lose my {thing}."
      - "I'm {t:sorry to hear} about the {thing}."
    handedness: [both]
    emotion: sad
    poses:
      a:
        both: {pos: [0.17, -0.15, -0.05], palm: in, fingers: down, hand: relaxed}
        waist: [0.0, 0.0, 0.16]
    stroke: [a]
    tempo: [0.6, 0.85]
    hold: [0.6, 1.0]

  - name: disappointed
    category: affective
    family: sad
    description: Both palms up dropping down to the sides, a disappointed letdown.
    meanings: [disappointed, oh well, too bad]
    triggers: [disappointed, oh well, too bad, what a pity]
    examples:
      - "{t:oh well|too bad|what a pity}, the {thing} didn't arrive."
      - "I'm a bit {t:disappointed} with the {place}."
    handedness: [both]
    emotion: sad
    poses:
      a: {both: {pos: [0.28, -0.24, 0.24], palm: up, fingers: fwd, hand: soft}}
      b: {both: {pos: [0.16, -0.26, -0.02], palm: in, fingers: down, hand: relaxed}}
    stroke: [a, b]
    segment_s: 0.45

  - name: surprised
    category: affective
    family: surprised
    description: Both open hands flung up beside the shoulders, palms forward, leaning back.
    meanings: [surprise, wow, I can't believe it]
    triggers: [wow, oh my, what a surprise, unbelievable]
    examples:
      - "{t}, look at this {thing}!"
      - "{t}, the {place} is beautiful!"
    handedness: [both]
    emotion: surprised
    poses:
      a:
        both: {pos: [0.22, -0.28, 0.36], palm: fwd, fingers: up, hand: open}
        waist: [0.0, 0.0, -0.07]
    stroke: [a]
    tempo: [1.2, 1.5]
    hold: [0.4, 0.8]

  - name: frustrated
    category: affective
    family: frustrated
    description: Both clawed hands shaking in front of the chest in frustration.
    meanings: [frustrated, annoying, ugh]
    triggers: [frustrating, annoying, ugh, so irritating]
    examples:
      - "It's so {t:frustrating|annoying} when the {thing} breaks."
      - "{t:ugh}, the {place} is full again."
      - "That noise is {t:so irritating}."
    handedness: [both]
    emotion: angry
    poses:
      a: {both: {pos: [0.28, -0.18, 0.22], palm: back_in, fingers: up, hand: claw}}
      b: {both: {pos: [0.29, -0.19, 0.26], palm: back_in, fingers: up, hand: claw}}
    stroke: [a, b]
    repeat: [2, 3]
    segment_s: 0.15

  - name: overwhelmed
    category: affective
    family: frustrated
    description: Both hands raised to the sides of the head, overwhelmed.
    meanings: [overwhelmed, too much, stressed]
    triggers: [overwhelmed, too much, stressed, drives me crazy]
    examples:
      - "There's {t:too much} work at the {place}."
      - "Honestly, I'm {t:overwhelmed|stressed}."
      - "The {thing} {t:drives me crazy}."
    handedness: [both]
    emotion: angry
    poses:
      a: {both: {pos: [0.12, -0.19, 0.46], palm: in, fingers: up, hand: claw}}
    stroke: [a]
    hold: [0.6, 1.0]

  - name: angry
    category: affective
    family: angry
    description: Both fists pressed down low and tense, shaking slightly.
    meanings: [angry, furious, mad]
    triggers: [angry, furious, mad, outraged]
    examples:
      - "I'm {t} about the {thing}."
      - "{person} was {t} at the {place}."
    handedness: [both]
    emotion: angry
    poses:
      a: {both: {pos: [0.24, -0.22, 0.03], palm: in, fingers: fwd_down, hand: fist}}
      b: {both: {pos: [0.25, -0.22, 0.00], palm: in, fingers: fwd_down, hand: fist}}
    stroke: [a, b, a, b]
    segment_s: 0.14

  - name: shrug
    category: affective
    family: dont_know
    description: Palms up turned out to the sides, elbows bent, a shrug.
    meanings: [I don't know, who knows, whatever]
    triggers: [i don't know, who knows, whatever, no idea]
    examples:
      - "{t:i don't know|who knows} where the {thing} went."
      - "{t:whatever|no idea}, maybe ask at the {place}."
    handedness: [both]
    poses:
      a:
        both: {pos: [0.23, -0.27, 0.06], palm: up, fingers: fwd_out, hand: soft}
        waist: [0.0, 0.0, -0.04]
    stroke: [a]
    hold: [0.4, 0.8]

  - name: sincere_chest_pat
    category: affective
    family: sincere
    description: Flat hand patting the chest, speaking from the heart.
    meanings: [honestly, sincerely, I mean it]
    triggers: [honestly, sincerely, from the heart, i mean it]
    examples:
      - "{t:honestly|sincerely}, I loved the {thing}."
      - "I say this {t:from the heart}: the {place} changed my life."
      - "I loved the {thing}, {t:i mean it}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.17, -0.07, 0.22], palm: back, fingers: in_up, hand: flat}}
      b: {right: {pos: [0.20, -0.07, 0.22], palm: back, fingers: in_up, hand: flat}}
    stroke: [a, b, a]
    segment_s: 0.22

  - name: welcome_arms
    category: affective
    family: welcome
    description: Both arms opening wide with the palms up, welcoming.
    meanings: [welcome, come in, make yourself at home]
    triggers: [welcome, come in, make yourself at home, glad you're here]
    examples:
      - "{t:welcome} to the {place}!"
      - "{t:come in|make yourself at home}, {person}, we've been waiting."
      - "I'm so {t:glad you're here}."
    handedness: [both]
    emotion: happy
    poses:
      a: {both: {pos: [0.30, -0.20, 0.16], palm: up, fingers: fwd, hand: soft}}
      b: {both: {pos: [0.24, -0.44, 0.20], palm: up_fwd, fingers: out, hand: open}}
    stroke: [a, b]
    segment_s: 0.5

  - name: scared
    category: affective
    family: scared
    description: Both hands raised close in front of the chest, palms out defensively, leaning back.
    meanings: [scared, afraid, terrified]
    triggers: [scary, afraid, terrified, frightening]
    examples:
      - "The {thing} was really {t:scary|frightening}."
      - "I'm {t:afraid|terrified} of the dark {place}."
    handedness: [both]
    emotion: surprised
    poses:
      a:
        both: {pos: [0.26, -0.13, 0.32], palm: fwd, fingers: up, hand: claw}
        waist: [0.0, 0.0, -0.08]
    stroke: [a]
    hold: [0.5, 0.9]

  - name: disgust_push
    category: affective
    family: disgust
    description: Palm pushing away to the side, turning from something unpleasant.
    meanings: [disgusting, gross, no thanks]
    triggers: [disgusting, gross, yuck, no thanks]
    examples:
      - "That {thing} smells {t:disgusting|gross}."
      - "The food at the {place} was {t:disgusting|gross}."
      - "{t:yuck|no thanks}, I don't want the {thing}."
    handedness: [right, left]
    emotion: angry
    poses:
      a:
        right: {pos: [0.24, -0.12, 0.28], palm: fwd, fingers: up, hand: flat}
        waist: [0.08, 0.0, -0.04]
      b:
        right: {pos: [0.32, -0.34, 0.28], palm: fwd_out, fingers: up, hand: flat}
        waist: [0.12, 0.0, -0.04]
    stroke: [a, b]
    segment_s: 0.35

  - name: proud_hips
    category: affective
    family: proud
    description: Both hands on the hips, chest out, proud.
    meanings: [proud, confident, satisfied]
    triggers: [proud, confident, satisfied, i did it myself]
    examples:
      - "I'm so {t:proud} of the {thing}."
      - "She was {t:proud|confident|satisfied} after the show at the {place}."
      - "Look at this {thing}, {t:i did it myself}."
    handedness: [both]
    emotion: happy
    poses:
      a:
        both: {pos: [0.05, -0.25, 0.03], palm: in, fingers: down_fwd, hand: relaxed}
        waist: [0.0, 0.0, -0.06]
    stroke: [a]
    hold: [0.6, 1.0]

  - name: laugh_belly
    category: affective
    family: laugh
    description: Hand patting the belly while laughing.
    meanings: [funny, hilarious, laughing]
    triggers: [funny, hilarious, so funny, made me laugh]
    examples:
      - "The story about the {thing} was {t:funny|hilarious|so funny}."
      - "{person} is {t:hilarious|so funny}."
      - "{person} {t:made me laugh} at the {place}."
    handedness: [right, left]
    emotion: happy
    poses:
      a: {right: {pos: [0.17, -0.08, 0.06], palm: back, fingers: in, hand: relaxed}}
      b: {right: {pos: [0.20, -0.08, 0.07], palm: back, fingers: in, hand: relaxed}}
    stroke: [a, b, a, b]
    segment_s: 0.18

  - name: calm_down
    category: affective
    family: calm
    description: Both palms down pressing slowly down, calming things down.
    meanings: [calm down, relax, easy]
    triggers: [calm down, relax, take it easy, easy now]
    examples:
      - "{t}, the {thing} is fine."
      - "Just {t:calm down|relax|take it easy}, we'll find the {place}."
    handedness: [both]
    emotion: calm
    poses:
      a: {both: {pos: [0.32, -0.18, 0.22], palm: down, fingers: fwd, hand: flat}}
      b: {both: {pos: [0.32, -0.19, 0.10], palm: down, fingers: fwd, hand: flat}}
    stroke: [a, b, a, b]
    tempo: [0.6, 0.9]
    segment_s: 0.4

  - name: facepalm
    category: affective
    family: oops
    description: Hand raised in front of the eyes with the head bowed, embarrassed.
    meanings: [oh no, my mistake, how embarrassing]
    triggers: [oh no, my bad, how embarrassing, silly me]
    examples:
      - "{t}, I forgot the {thing}."
      - "{t}, we went to the wrong {place}."
    handedness: [right, left]
    poses:
      a:
        right: {pos: [0.22, -0.06, 0.40], palm: back, fingers: up_in, hand: soft}
        waist: [0.0, 0.0, 0.1]
    stroke: [a]
    hold: [0.6, 1.0]

  - name: relief
    category: affective
    family: relief
    description: Hand wiping across the brow, relieved.
    meanings: [relief, phew, thank goodness]
    triggers: [phew, what a relief, thank goodness, that was close]
    examples:
      - "{t}, the {thing} still works."
      - "{t}, we made it to the {place}."
    handedness: [right, left]
    emotion: calm
    poses:
      a: {right: {pos: [0.22, -0.10, 0.44], palm: back, fingers: in, hand: soft}}
      b: {right: {pos: [0.22, -0.26, 0.42], palm: back, fingers: in_up, hand: soft}}
    stroke: [a, b]
    segment_s: 0.4
