# Emblems: conventional hand signs with a fixed meaning.
classes:
  - name: ok_sign
    category: emblem
    family: approve
    description: Thumb and index forming a ring, other fingers up, shown to the listener.
    meanings: [okay, all good, perfect]
    triggers: [okay, all good, perfect, that's fine]
    examples:
      - "{t:okay|all good|perfect}, the {thing} is ready."
      - "Everything at the {place} is {t:okay|all good|perfect}."
      - "If you want the {thing}, {t:that's fine}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.30, -0.20, 0.28], palm: fwd, fingers: up, hand: ok}}
    stroke: [a]
    hold: [0.5, 0.9]

  - name: thumbs_up
    category: emblem
    family: approve
    description: Fist with the thumb up, pushed slightly forward.
    meanings: [good, well done, I agree]
    triggers: [good job, great, nice work, sounds good]
    examples:
      - "{t:good job|great|nice work}, the {thing} looks fantastic!"
      - "That {t:sounds good}, see you at the {place}."
      - "That's {t:great}, see you at the {place}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.30, -0.20, 0.18], palm: in, fingers: fwd_up, hand: thumb_up}}
      b: {right: {pos: [0.33, -0.20, 0.16], palm: in, fingers: fwd_up, hand: thumb_up}}
    stroke: [a, b]
    hold: [0.4, 0.8]

  - name: double_thumbs_up
    category: emblem
    family: approve
    description: Both fists with thumbs up in front of the chest.
    meanings: [excellent, full approval, fantastic]
    triggers: [excellent, fantastic, brilliant, wonderful job]
    examples:
      - "{t}! You finished the {thing} {time}."
      - "The show at the {place} was {t:excellent|fantastic|brilliant}."
    handedness: [both]
    emotion: happy
    poses:
      a: {both: {pos: [0.30, -0.18, 0.18], palm: in, fingers: fwd_up, hand: thumb_up}}
      b: {both: {pos: [0.32, -0.19, 0.16], palm: in, fingers: fwd_up, hand: thumb_up}}
    stroke: [a, b]
    hold: [0.4, 0.8]

  - name: thumbs_down
    category: emblem
    family: disapprove
    description: Fist turned over with the thumb pointing down.
    meanings: [bad, I disagree, not good]
    triggers: [bad idea, not good, terrible, thumbs down]
    examples:
      - "Skipping the {place} is a {t:bad idea}."
      - "The {thing} was {t:not good|terrible}, to be honest."
      - "I give the {thing} a {t:thumbs down}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.32, -0.20, 0.16], palm: out, fingers: fwd_down, hand: thumb_up}}
      b: {right: {pos: [0.32, -0.20, 0.11], palm: out, fingers: fwd_down, hand: thumb_up}}
    stroke: [a, b]
    hold: [0.4, 0.7]

  - name: victory
    category: emblem
    family: victory
    description: Index and middle finger raised in a V, palm to the listener.
    meanings: [victory, peace, we won]
    triggers: [peace, victory, we won, peace out]
    examples:
      - "{t:victory|we won}! Our team took the {thing}."
      - "Alright everyone, {t:peace|peace out}, see you at the {place}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.24, -0.24, 0.40], palm: fwd, fingers: up, hand: victory}}
    stroke: [a]
    hold: [0.5, 0.9]

  - name: stop_palm
    category: emblem
    family: stop
    description: Arm pushed forward with a flat vertical palm facing the listener.
    meanings: [stop, halt, don't come closer]
    triggers: [stop, halt, hold it, stop right there]
    examples:
      - "{t}! The {thing} is still hot."
      - "Please {t:stop}, the {place} is closed."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.28, -0.14, 0.24], palm: fwd, fingers: up, hand: flat}}
      b: {right: {pos: [0.40, -0.14, 0.26], palm: fwd, fingers: up, hand: flat}}
    stroke: [a, b]
    segment_s: 0.25
    hold: [0.4, 0.8]

  - name: come_here
    category: emblem
    family: come_here
    description: Palm up, fingers curling towards oneself repeatedly, beckoning.
    meanings: [come here, come closer, join me]
    triggers: [come here, come closer, come over, join me]
    examples:
      - "{t}, I want to show you the {thing}."
      - "Hey {person}, {t}!"
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.34, -0.16, 0.14], palm: up, fingers: fwd, hand: open}}
      b: {right: {pos: [0.29, -0.16, 0.16], palm: up, fingers: fwd, hand: claw}}
    stroke: [a, b]
    repeat: [2, 3]
    segment_s: 0.25

  - name: call_me
    category: emblem
    family: call_me
    description: Thumb and little finger spread like a phone receiver held beside the face.
    meanings: [call me, phone, give me a ring]
    triggers: [call me, give me a call, phone me, give me a ring]
    examples:
      - "{t} when you get to the {place}."
      - "If the {thing} breaks, just {t}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.18, -0.24, 0.38], palm: in, fingers: fwd, hand: call_me}}
      b: {right: {pos: [0.19, -0.25, 0.40], palm: in, fingers: fwd, hand: call_me}}
    stroke: [a, b, a]
    segment_s: 0.25

  - name: hush
    category: emblem
    family: quiet
    description: Index finger raised upright in front of the mouth.
    meanings: [quiet, hush, keep it secret]
    triggers: [quiet, shh, keep it down, it's a secret]
    examples:
      - "{t:quiet|shh}, the baby is sleeping in the {place}."
      - "Don't tell {person}, {t:it's a secret}."
      - "Please {t:keep it down}, the baby is sleeping in the {place}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.22, -0.04, 0.40], palm: in, fingers: up, hand: point}}
    stroke: [a]
    hold: [0.6, 1.0]

  - name: count_one
    category: emblem
    family: count_one
    description: One finger (index) raised, palm to the listener.
    meanings: [one, first, a single one]
    triggers: [one, first, number one, only one]
    examples:
      - "I only need {t:one} {thing}."
      - "The {t:first} thing to do is visit the {place}."
      - "This {place} is {t:number one} in town."
      - "I have {t:only one} {thing} left."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.26, -0.22, 0.34], palm: fwd, fingers: up, hand: point}}
    stroke: [a]
    hold: [0.4, 0.8]

  - name: count_two
    extends: count_one
    category: emblem
    family: count_two
    description: Two fingers (index and middle) raised, palm to the listener.
    meanings: [two, second, a pair]
    triggers: [two, second, a couple, a pair]
    examples:
      - "We have {t:two} {thing}s left."
      - "The {t:second} stop is the {place}."
      - "Give me {t:a couple} of minutes."
      - "I bought {t:a pair} of shoes."
    poses:
      a: {right: {hand: victory}}

  - name: count_three
    extends: count_one
    category: emblem
    family: count_three
    description: Three fingers (index, middle, ring) raised, palm to the listener.
    meanings: [three, third, a few]
    triggers: [three, third, three times, a trio]
    examples:
      - "I've been to the {place} {t:three times}."
      - "Give me {t:three} minutes."
      - "It's my {t:third} {thing} this week."
      - "They came as {t:a trio}."
    poses:
      a: {right: {hand: three}}

  - name: count_four
    extends: count_one
    category: emblem
    family: count_four
    description: Four fingers raised with the thumb folded, palm to the listener.
    meanings: [four, fourth]
    triggers: [four, fourth, four of them, a quartet]
    examples:
      - "There are {t:four} seats at the {place}."
      - "This is my {t:fourth} {thing} this year."
      - "I have {t:four of them} at home."
      - "They played as {t:a quartet} at the {place}."
    poses:
      a: {right: {hand: four}}

  - name: count_five
    extends: count_one
    category: emblem
    family: count_five
    description: All five fingers spread open, palm to the listener.
    meanings: [five, fifth, a handful]
    triggers: [five, fifth, a handful, five minutes]
    examples:
      - "Wait {t:five minutes}, I'm almost at the {place}."
      - "I bought {t:five} {thing}s."
      - "This is my {t:fifth} visit to the {place}."
      - "Just take {t:a handful}."
    poses:
      a: {right: {hand: open}}

  - name: heart
    category: emblem
    family: love
    description: Both hands curved to form a heart shape in front of the chest.
    meanings: [love, I love this, affection]
    triggers: [love you, with love, i love it, lots of love]
    examples:
      - "The {thing}? Oh, {t:i love it}!"
      - "Sending you {t:lots of love} from the {place}."
      - "{t:love you}, see you {time}."
      - "{t:with love}, from the {place}."
    handedness: [both]
    emotion: happy
    poses:
      a: {both: {pos: [0.28, -0.10, 0.26], palm: back, fingers: in_up, hand: cup}}
    stroke: [a]
    hold: [0.6, 1.0]

  - name: crossed_fingers
    category: emblem
    family: good_luck
    description: Raised hand with index and middle finger pressed close, fingers crossed for luck.
    meanings: [good luck, I hope so, fingers crossed]
    triggers: [fingers crossed, good luck, hopefully, i hope]
    examples:
      - "{t:good luck} with the {thing} {time}!"
      - "{t:hopefully|i hope} the {place} is still open."
      - "Keep your {t:fingers crossed} for {time}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.24, -0.22, 0.36], palm: fwd, fingers: up, hand: crossed}}
    stroke: [a]
    hold: [0.5, 0.9]

  - name: finger_wag_no
    category: emblem
    family: negation
    description: Raised index finger wagging side to side, meaning no.
    meanings: ["no", not allowed, don't do that]
    triggers: ["no", no way, not at all, don't do that]
    examples:
      - "Oh {t:no}, you can't take the {thing} to the {place}."
      - "{t:no way|not at all|don't do that}, that's not how it works."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.28, -0.18, 0.34], palm: fwd, fingers: up_out, hand: point}}
      b: {right: {pos: [0.28, -0.18, 0.34], palm: fwd, fingers: up_in, hand: point}}
    stroke: [a, b]
    repeat: [2, 3]
    segment_s: 0.2

  - name: wait_moment
    category: emblem
    family: wait
    description: Index raised and held still, asking for a moment.
    meanings: [one moment, wait a second, hold on]
    triggers: [one moment, just a second, hang on, wait a minute]
    examples:
      - "{t}, I'll get the {thing} for you."
      - "{t}, let me check the {place}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.30, -0.18, 0.32], palm: fwd, fingers: up, hand: point}}
    stroke: [a]
    hold: [0.7, 1.1]

  - name: so_so
    category: emblem
    family: uncertain
    description: Flat hand palm down rocking from side to side, meaning so-so.
    meanings: [so-so, more or less, average]
    triggers: [so-so, more or less, kind of, not bad]
    examples:
      - "The {thing} was {t:so-so|not bad}, honestly."
      - "The {place}? It's {t:so-so|not bad}."
      - "The {thing} is {t:more or less|kind of} finished."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.32, -0.16, 0.14], palm: down_in, fingers: fwd, hand: flat}}
      b: {right: {pos: [0.32, -0.16, 0.14], palm: down_out, fingers: fwd, hand: flat}}
    stroke: [a, b]
    repeat: [2, 3]
    segment_s: 0.22

  - name: time_out
    category: emblem
    family: pause
    description: One flat hand vertical under the other horizontal hand, making a T for time-out.
    meanings: [time out, let's take a break, pause]
    triggers: [time out, take a break, pause, a short break]
    examples:
      - "Okay, {t:time out|take a break}, let's meet at the {place}."
      - "{t:pause|time out}, I need a {thing}."
      - "Let's have {t:a short break} at the {place}."
    handedness: [right, left]
    poses:
      a:
        right: {pos: [0.31, -0.03, 0.26], palm: in, fingers: up, hand: flat}
        left: {pos: [0.31, 0.06, 0.42], palm: down, fingers: in, hand: flat}
    stroke: [a]
    hold: [0.5, 0.9]

  - name: air_quotes
    category: emblem
    family: air_quotes
    description: Both hands raised with two fingers bending twice, drawing quotation marks.
    meanings: [so-called, ironically, quote unquote]
    triggers: [so-called, supposedly, quote unquote, allegedly]
    examples:
      - "It was a {t:so-called|quote unquote} {thing}."
      - "The {thing} was {t:supposedly|allegedly} free."
      - "The {t:so-called} shortcut to the {place} took an hour."
    handedness: [both]
    poses:
      a: {both: {pos: [0.26, -0.20, 0.38], palm: fwd, fingers: up, hand: victory}}
      b: {both: {pos: [0.26, -0.20, 0.38], palm: fwd, fingers: up, hand: quote}}
    stroke: [a, b, a, b]
    segment_s: 0.2

  - name: drink
    category: emblem
    family: drink
    description: Hand gripping an invisible cup and tipping it towards the mouth.
    meanings: [drink, a coffee, thirsty]
    triggers: [drink, a coffee, thirsty, a cup of tea]
    examples:
      - "Would you like {t:a coffee|a cup of tea} at the {place}?"
      - "Let's grab {t:a coffee|a cup of tea} {time}."
      - "I'm so {t:thirsty} after the {place}."
      - "Let's {t:drink} something at the {place}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.28, -0.14, 0.20], palm: in, fingers: fwd, hand: grip}}
      b: {right: {pos: [0.24, -0.10, 0.34], palm: in, fingers: fwd_up, hand: grip}}
    stroke: [a, b]
    segment_s: 0.4

  - name: eat
    category: emblem
    family: eat
    description: Bunched fingertips moving towards the mouth, meaning food.
    meanings: [eat, food, hungry]
    triggers: [eat, food, hungry, lunch]
    examples:
      - "Let's {t:eat} at the {place} {time}."
      - "I'm so {t:hungry}, is there any {thing} left?"
      - "The {t:food|lunch} at the {place} was good."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.30, -0.14, 0.26], palm: back, fingers: up, hand: pinch}}
      b: {right: {pos: [0.24, -0.08, 0.36], palm: back, fingers: up, hand: pinch}}
    stroke: [a, b, a, b]
    segment_s: 0.25

  - name: money
    category: emblem
    family: money
    description: Palm-up hand rubbing thumb and fingertips together, meaning money.
    meanings: [money, expensive, cost]
    triggers: [money, expensive, costs a lot, cash]
    examples:
      - "That {thing} is really {t:expensive}."
      - "The {place} takes {t:cash} only."
      - "I spent a lot of {t:money} on the {thing}."
      - "The {thing} {t:costs a lot}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.32, -0.18, 0.22], palm: up, fingers: fwd, hand: pinch}}
      b: {right: {pos: [0.32, -0.18, 0.22], palm: up, fingers: fwd, hand: ok}}
    stroke: [a, b, a, b]
    segment_s: 0.18

  - name: write_check
    category: emblem
    family: write
    description: Pinched fingers scribbling in the air, as if writing or signing.
    meanings: [write it down, the bill please, sign here]
    triggers: [write it down, the bill, sign here, take notes]
    examples:
      - "Could you {t:write it down|sign here|take notes} before we leave the {place}?"
      - "Can we have {t:the bill}, please?"
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.34, -0.12, 0.08], palm: down, fingers: fwd, hand: pinch}}
      b: {right: {pos: [0.35, -0.07, 0.07], palm: down, fingers: fwd, hand: pinch}}
      c: {right: {pos: [0.34, -0.03, 0.06], palm: down, fingers: fwd, hand: pinch}}
    stroke: [a, b, c, b]
    segment_s: 0.2

  - name: tap_wrist_time
    category: emblem
    family: time
    description: Index finger pointing twice at the other, raised wrist (the watch), asking about the time.
    meanings: [what time is it, hurry up, we're late]
    triggers: [what time, hurry up, running late, no time]
    examples:
      - "{t:hurry up}, the {place} closes soon!"
      - "Sorry, I'm {t:running late} for the {thing}."
      - "{t:what time} does the {place} open?"
      - "There's {t:no time} left."
    handedness: [right, left]
    poses:
      a:
        right: {pos: [0.27, -0.06, 0.31], palm: back, fingers: in_down, hand: point}
        left: {pos: [0.33, 0.21, 0.12], palm: down, fingers: in, hand: relaxed}
      b:
        right: {pos: [0.27, -0.05, 0.28], palm: back, fingers: in_down, hand: point}
        left: {pos: [0.33, 0.21, 0.12], palm: down, fingers: in, hand: relaxed}
    stroke: [a, b, a, b]
    segment_s: 0.2
