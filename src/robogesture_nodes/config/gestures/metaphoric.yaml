# Metaphoric gestures: abstract ideas shown as space, objects and movement.
classes:
  - name: idea
    category: metaphoric
    family: idea
    description: Index finger flicking up beside the head, a sudden idea.
    meanings: [an idea, I've got it, inspiration]
    triggers: [idea, i've got it, eureka, a thought]
    examples:
      - "I have an {t:idea} for the {thing}!"
      - "Oh, {t:i've got it|eureka}, we could meet at the {place}."
      - "I just had {t:a thought} about the {thing}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.18, -0.20, 0.40], palm: fwd, fingers: up, hand: point}}
      b: {right: {pos: [0.20, -0.22, 0.50], palm: fwd, fingers: up, hand: point}}
    stroke: [a, b]
    segment_s: 0.25

  - name: thinking
    category: metaphoric
    family: thinking
    description: Hand raised to the chin, thinking something over.
    meanings: [thinking, let me think, wondering]
    triggers: [think, let me think, wonder, consider]
    examples:
      - "Hmm, {t:let me think} about the {thing} for a moment."
      - "I {t:wonder} if the {place} is open {time}."
      - "I {t:think} the {thing} is ready."
      - "We should {t:consider} the {place}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.22, -0.07, 0.33], palm: back_in, fingers: up, hand: relaxed}}
    stroke: [a]
    hold: [0.7, 1.2]

  - name: offering
    category: metaphoric
    family: present
    description: One palm-up hand moving forward, offering or presenting something.
    meanings: [here you go, I offer, presenting]
    triggers: [here you go, here it is, let me show you, i give you]
    examples:
      - "{t:here you go|here it is}, this is the {thing} you asked for."
      - "And {t:here it is}, the famous {place}."
      - "{t:let me show you} the {place}."
      - "{t:i give you} the {thing}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.26, -0.18, 0.10], palm: up, fingers: fwd, hand: soft}}
      b: {right: {pos: [0.38, -0.16, 0.14], palm: up, fingers: fwd, hand: soft}}
    stroke: [a, b]
    segment_s: 0.4

  - name: explaining
    category: metaphoric
    family: present
    description: Both palms up in front, moving forward in small beats while explaining.
    meanings: [explaining, you see, basically]
    triggers: [explain, you see, basically, the thing is]
    examples:
      - "{t:you see|basically|the thing is}, the {thing} needs more time."
      - "Let me {t:explain} how the {place} works."
    handedness: [both]
    poses:
      a: {both: {pos: [0.30, -0.18, 0.12], palm: up, fingers: fwd_out, hand: soft}}
      b: {both: {pos: [0.34, -0.20, 0.14], palm: up, fingers: fwd_out, hand: soft}}
    stroke: [a, b, a, b]
    segment_s: 0.28

  - name: on_one_hand
    category: metaphoric
    family: on_one_hand
    description: Right palm up held out to the right side, presenting one option.
    meanings: [on one hand, one option, one side of it]
    triggers: [on one hand, on the one hand, one option, one way]
    examples:
      - "{t:on one hand|on the one hand}, the {place} is cheap."
      - "{t:one option} is to take the {thing}."
      - "{t:one way} is to go past the {place}."
    handedness: [right]
    poses:
      a: {right: {pos: [0.30, -0.30, 0.12], palm: up, fingers: fwd_out, hand: soft}}
    stroke: [a]
    hold: [0.5, 0.9]

  - name: on_other_hand
    category: metaphoric
    family: on_other_hand
    description: Left palm up held out to the left side, presenting the other option.
    meanings: [on the other hand, alternatively, the other side]
    triggers: [on the other hand, alternatively, but then again, the other option]
    examples:
      - "{t:on the other hand|alternatively|but then again}, the {place} is far away."
      - "{t:the other option} is the {thing}."
    handedness: [left]
    poses:
      a: {left: {pos: [0.30, 0.30, 0.12], palm: up, fingers: fwd_out, hand: soft}}
    stroke: [a]
    hold: [0.5, 0.9]

  - name: enumerating
    category: metaphoric
    family: enumerate
    description: Index tapping down at successive points from right to left, listing items.
    meanings: [listing, first of all, several points]
    triggers: [first of all, firstly, a few points, several things]
    examples:
      - "{t:first of all|firstly}, check the {thing}, then call {person}."
      - "I have {t:a few points|several things} to say about the {place}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.34, -0.22, 0.20], palm: down, fingers: fwd, hand: point}}
      b: {right: {pos: [0.35, -0.22, 0.14], palm: down, fingers: fwd, hand: point}}
      c: {right: {pos: [0.34, -0.13, 0.20], palm: down, fingers: fwd, hand: point}}
      d: {right: {pos: [0.35, -0.13, 0.14], palm: down, fingers: fwd, hand: point}}
      e: {right: {pos: [0.34, -0.04, 0.20], palm: down, fingers: fwd, hand: point}}
      f: {right: {pos: [0.35, -0.04, 0.14], palm: down, fingers: fwd, hand: point}}
    stroke: [a, b, c, d, e, f]
    segment_s: 0.2

  - name: weighing
    category: metaphoric
    family: weighing
    description: Both palms up moving up and down in alternation, weighing two options.
    meanings: [weighing, comparing, pros and cons]
    triggers: [compare, weigh, pros and cons, on balance]
    examples:
      - "Let's {t:compare|weigh} the {thing} and the other one."
      - "We should list the {t:pros and cons} before choosing the {place}."
      - "{t:on balance}, the {place} is better."
    handedness: [both]
    poses:
      a:
        right: {pos: [0.30, -0.18, 0.20], palm: up, fingers: fwd, hand: soft}
        left: {pos: [0.30, 0.18, 0.10], palm: up, fingers: fwd, hand: soft}
      b:
        right: {pos: [0.30, -0.18, 0.10], palm: up, fingers: fwd, hand: soft}
        left: {pos: [0.30, 0.18, 0.20], palm: up, fingers: fwd, hand: soft}
    stroke: [a, b, a]
    segment_s: 0.4

  - name: balance
    category: metaphoric
    family: weighing
    description: Both flat palms down level, tilting slightly, keeping a balance.
    meanings: [balance, equal, fair]
    triggers: [balance, equal, fair, even out]
    examples:
      - "It's all about {t:balance} at the {place}."
      - "Both teams got an {t:equal} share of {thing}s."
      - "That sounds {t:fair} to me."
      - "Prices will {t:even out} {time}."
    handedness: [both]
    poses:
      a: {both: {pos: [0.32, -0.22, 0.16], palm: down, fingers: fwd, hand: flat}}
      b:
        right: {pos: [0.32, -0.22, 0.19], palm: down, fingers: fwd, hand: flat}
        left: {pos: [0.32, 0.22, 0.13], palm: down, fingers: fwd, hand: flat}
      c:
        right: {pos: [0.32, -0.22, 0.13], palm: down, fingers: fwd, hand: flat}
        left: {pos: [0.32, 0.22, 0.19], palm: down, fingers: fwd, hand: flat}
    stroke: [a, b, c, a]
    segment_s: 0.35

  - name: process
    category: metaphoric
    family: process
    description: Both hands rolling forward around each other, an ongoing process.
    meanings: [process, keep going, over and over]
    triggers: [process, keep going, over and over, continuously]
    examples:
      - "It's a long {t:process}, but the {thing} gets better."
      - "You just {t:keep going} until it works."
      - "We did it {t:over and over}."
      - "The {place} runs {t:continuously}."
    handedness: [both]
    poses:
      a: {both: {pos: [0.30, -0.10, 0.24], palm: back, fingers: in, hand: soft}}
      b: {both: {pos: [0.36, -0.10, 0.18], palm: back_down, fingers: in, hand: soft}}
      c: {both: {pos: [0.30, -0.10, 0.12], palm: back, fingers: in, hand: soft}}
      d: {both: {pos: [0.25, -0.10, 0.18], palm: back_up, fingers: in, hand: soft}}
    stroke: [a, b, c, d]
    repeat: [1, 2]
    segment_s: 0.22

  - name: step_by_step
    category: metaphoric
    family: step
    description: Flat vertical hand chopping down at successive steps moving sideways.
    meanings: [step by step, one at a time, in stages]
    triggers: [step by step, one at a time, in stages, stage by stage]
    examples:
      - "We'll build the {thing} {t}."
      - "Let's go through the {place} {t}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.34, -0.04, 0.22], palm: in, fingers: fwd, hand: flat}}
      b: {right: {pos: [0.35, -0.04, 0.15], palm: in, fingers: fwd, hand: flat}}
      c: {right: {pos: [0.34, -0.17, 0.22], palm: in, fingers: fwd, hand: flat}}
      d: {right: {pos: [0.35, -0.17, 0.15], palm: in, fingers: fwd, hand: flat}}
      e: {right: {pos: [0.33, -0.30, 0.22], palm: in, fingers: fwd, hand: flat}}
      f: {right: {pos: [0.34, -0.30, 0.15], palm: in, fingers: fwd, hand: flat}}
    stroke: [a, b, c, d, e, f]
    segment_s: 0.2

  - name: future
    category: metaphoric
    family: future
    description: Palm-down hand moving forward, away from the body, towards the future.
    meanings: [the future, later, ahead]
    triggers: [the future, tomorrow, later on, next year]
    examples:
      - "{t:tomorrow|next year|later on} we will open a new {place}."
      - "I'll bring the {thing} {t:tomorrow|next year|later on}."
      - "In {t:the future} we will have more {thing}s."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.26, -0.18, 0.18], palm: down, fingers: fwd, hand: soft}}
      b: {right: {pos: [0.44, -0.18, 0.22], palm: down, fingers: fwd, hand: soft}}
    stroke: [a, b]
    segment_s: 0.45

  - name: past
    category: metaphoric
    family: past
    description: Palm-back hand tossing back over the shoulder, towards the past.
    meanings: [the past, long ago, before]
    triggers: [the past, yesterday, long ago, used to]
    examples:
      - "{t:long ago} this {place} was a farm."
      - "I {t:used to} have a {thing} like that."
      - "In {t:the past} we went to the {place} a lot."
      - "I saw {person} {t:yesterday}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.24, -0.22, 0.26], palm: back, fingers: up, hand: soft}}
      b: {right: {pos: [0.18, -0.30, 0.34], palm: back, fingers: up, hand: soft}}
    stroke: [a, b]
    segment_s: 0.4

  - name: together
    category: metaphoric
    family: together
    description: Both hands coming together in front of the body, joining.
    meanings: [together, join, unite]
    triggers: [together, join, unite, combine]
    examples:
      - "Let's work {t:together} on the {thing}."
      - "The two groups {t:join|unite|combine} at the {place}."
    handedness: [both]
    poses:
      a: {both: {pos: [0.30, -0.26, 0.20], palm: in, fingers: fwd, hand: soft}}
      b: {both: {pos: [0.32, -0.08, 0.22], palm: in, fingers: fwd, hand: soft}}
    stroke: [a, b]
    segment_s: 0.45

  - name: connect
    category: metaphoric
    family: together
    description: Both pinched hands moving towards each other and meeting, linking two things.
    meanings: [connect, link, relationship]
    triggers: [connect, link, relationship, in between]
    examples:
      - "There is a {t:link|relationship} between the {thing} and the {place}."
      - "Let's {t:connect|link} the two teams."
      - "The {place} is {t:in between} the bank and the park."
    handedness: [both]
    poses:
      a: {both: {pos: [0.32, -0.22, 0.22], palm: in, fingers: fwd, hand: pinch}}
      b: {both: {pos: [0.33, -0.08, 0.22], palm: in, fingers: fwd, hand: pinch}}
    stroke: [a, b]
    segment_s: 0.45

  - name: apart
    category: metaphoric
    family: apart
    description: Both hands starting together and moving apart, separating.
    meanings: [separate, apart, divide]
    triggers: [separate, apart, divide, split up]
    examples:
      - "Keep the {thing}s {t:apart|separate}."
      - "We had to {t:split up|separate|divide} at the {place}."
    handedness: [both]
    poses:
      a: {both: {pos: [0.32, -0.11, 0.20], palm: out, fingers: fwd, hand: soft}}
      b: {both: {pos: [0.30, -0.34, 0.20], palm: out, fingers: fwd, hand: soft}}
    stroke: [a, b]
    segment_s: 0.45

  - name: everything
    category: metaphoric
    family: everything
    description: Both hands drawing a large circle outward and around, meaning the whole thing.
    meanings: [everything, all of it, the whole thing]
    triggers: [everything, all of it, the whole thing, entirely]
    examples:
      - "{t:everything} at the {place} was perfect."
      - "She told me {t:everything} about the {thing}."
      - "I read {t:the whole thing|all of it}."
      - "The {place} is {t:entirely} new."
    handedness: [both]
    poses:
      a: {both: {pos: [0.34, -0.10, 0.32], palm: fwd, fingers: up, hand: soft}}
      b: {both: {pos: [0.30, -0.40, 0.22], palm: fwd_in, fingers: fwd_out, hand: soft}}
      c: {both: {pos: [0.34, -0.12, 0.08], palm: up, fingers: fwd, hand: soft}}
    stroke: [a, b, c]
    segment_s: 0.4

  - name: nothing
    category: metaphoric
    family: nothing
    description: Both palms down crossing low and sweeping outward, meaning none at all.
    meanings: [nothing, none, finished]
    triggers: [nothing, none, zero, all gone]
    examples:
      - "There was {t:nothing} left at the {place}."
      - "I've got {t:nothing} to add about the {thing}."
      - "The {thing}s are {t:all gone}."
      - "We had {t:zero|none} left."
    handedness: [both]
    poses:
      a: {both: {pos: [0.34, -0.08, 0.08], palm: down, fingers: fwd, hand: flat}}
      b: {both: {pos: [0.30, -0.38, 0.04], palm: down, fingers: fwd_out, hand: flat}}
    stroke: [a, b]
    segment_s: 0.3

  - name: important
    category: metaphoric
    family: important
    description: Raised index finger beating down firmly, stressing a point.
    meanings: [important, crucial, this matters]
    triggers: [important, crucial, the key point, really matters]
    examples:
      - "This is {t:important|crucial}: bring the {thing}."
      - "It's {t:important|crucial} to arrive at the {place} early."
      - "Here is {t:the key point}: the {place} closes early."
      - "This {t:really matters} to {person}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.32, -0.16, 0.32], palm: in, fingers: up_fwd, hand: point}}
      b: {right: {pos: [0.35, -0.16, 0.22], palm: in, fingers: fwd, hand: point}}
    stroke: [a, b, a, b]
    segment_s: 0.22

  - name: precise
    category: metaphoric
    family: precise
    description: Thumb and index pinched, held forward and nudged, showing precision.
    meanings: [exactly, precisely, specifically]
    triggers: [exactly, precisely, specifically, to be precise]
    examples:
      - "That's {t:exactly|precisely} the {thing} I wanted."
      - "We meet at nine, {t:to be precise}."
      - "I mean {t:specifically} the {thing}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.34, -0.14, 0.26], palm: in, fingers: fwd_up, hand: pinch}}
      b: {right: {pos: [0.36, -0.14, 0.22], palm: in, fingers: fwd_up, hand: pinch}}
    stroke: [a, b, a]
    segment_s: 0.22

  - name: question
    category: metaphoric
    family: question
    description: Both open palms up and out towards the listener, asking.
    meanings: [what, why, asking a question]
    triggers: [what, why, how come, what do you think]
    examples:
      - "So, {t:what} happened at the {place}?"
      - "And {t:why} is the {thing} so expensive?"
      - "{t:how come} the {thing} is so expensive?"
      - "{t:what do you think} about the {place}?"
    handedness: [both]
    poses:
      a: {both: {pos: [0.32, -0.20, 0.12], palm: up, fingers: fwd_out, hand: soft}}
      b: {both: {pos: [0.33, -0.22, 0.15], palm: up, fingers: fwd_out, hand: open}}
    stroke: [a, b]
    segment_s: 0.3
    hold: [0.4, 0.7]

  - name: uncertain_tilt
    category: metaphoric
    family: uncertain
    description: Both palms up tilting in alternation, maybe this, maybe that.
    meanings: [maybe, perhaps, not sure]
    triggers: [maybe, perhaps, i'm not sure, it depends]
    examples:
      - "{t:maybe|perhaps} the {place} is still open."
      - "{t}, the {thing} could work."
    handedness: [both]
    poses:
      a:
        right: {pos: [0.30, -0.20, 0.14], palm: up_in, fingers: fwd, hand: soft}
        left: {pos: [0.30, 0.20, 0.12], palm: up_out, fingers: fwd, hand: soft}
      b:
        right: {pos: [0.30, -0.20, 0.12], palm: up_out, fingers: fwd, hand: soft}
        left: {pos: [0.30, 0.20, 0.14], palm: up_in, fingers: fwd, hand: soft}
    stroke: [a, b, a]
    segment_s: 0.3

  - name: build_up
    category: metaphoric
    family: build
    description: Flat palms down stacking on top of each other in turn, building upwards.
    meanings: [build, stack up, layer by layer]
    triggers: [build, stack up, layer by layer, piece by piece]
    examples:
      - "We {t:build|stack up} new {thing}s every year."
      - "You get better {t:layer by layer|piece by piece}."
    handedness: [right, left]
    poses:
      a:
        right: {pos: [0.32, -0.10, 0.10], palm: down, fingers: fwd, hand: flat}
        left: {pos: [0.32, 0.10, 0.17], palm: down, fingers: fwd, hand: flat}
      b:
        right: {pos: [0.32, -0.10, 0.24], palm: down, fingers: fwd, hand: flat}
        left: {pos: [0.32, 0.10, 0.17], palm: down, fingers: fwd, hand: flat}
      c:
        right: {pos: [0.32, -0.10, 0.24], palm: down, fingers: fwd, hand: flat}
        left: {pos: [0.32, 0.10, 0.31], palm: down, fingers: fwd, hand: flat}
    stroke: [a, b, c]
    segment_s: 0.3

  - name: focus
    category: metaphoric
    family: focus
    description: Two flat parallel hands, palms facing, pushing forward along a line.
    meanings: [focus, concentrate, straight to the point]
    triggers: [focus, concentrate, straight to the point, stay on track]
    examples:
      - "Let's {t:focus|concentrate} on the {thing}."
      - "We need to {t:focus|concentrate|stay on track} {time}."
      - "Let me get {t:straight to the point}."
    handedness: [both]
    poses:
      a: {both: {pos: [0.30, -0.13, 0.22], palm: in, fingers: fwd, hand: flat}}
      b: {both: {pos: [0.40, -0.12, 0.24], palm: in, fingers: fwd, hand: flat}}
    stroke: [a, b]
    segment_s: 0.4

  - name: change
    category: metaphoric
    family: change
    description: Both hands turning over in opposite directions, one thing becoming another.
    meanings: [change, transform, switch]
    triggers: [change, transform, switch, turn into]
    examples:
      - "The {place} will {t:change|transform} a lot."
      - "Can we {t:change|switch} the {thing}?"
      - "The {place} will {t:turn into} a park."
    handedness: [both]
    poses:
      a:
        right: {pos: [0.32, -0.14, 0.18], palm: down, fingers: fwd, hand: soft}
        left: {pos: [0.32, 0.14, 0.18], palm: up, fingers: fwd, hand: soft}
      b:
        right: {pos: [0.32, -0.14, 0.18], palm: up, fingers: fwd, hand: soft}
        left: {pos: [0.32, 0.14, 0.18], palm: down, fingers: fwd, hand: soft}
    stroke: [a, b]
    segment_s: 0.4

  - name: remember
    category: metaphoric
    family: remember
    description: Index finger raised to the temple, keeping something in mind.
    meanings: [remember, keep in mind, memory]
    triggers: [remember, keep in mind, don't forget, memory]
    examples:
      - "{t:remember|don't forget} to bring the {thing}."
      - "I {t:remember} the {place} from my childhood."
      - "{t:keep in mind} that the {place} closes early."
      - "The {place} brings back a {t:memory}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.12, -0.19, 0.45], palm: in_down, fingers: in_up, hand: point}}
    stroke: [a]
    hold: [0.5, 0.9]
