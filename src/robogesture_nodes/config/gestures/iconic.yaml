# Iconic gestures: the hands depict size, shape, height or movement.
classes:
  - name: big
    category: iconic
    family: big
    description: Both hands, palms facing, spreading far apart to show something big.
    meanings: [big, huge, enormous]
    triggers: [big, huge, enormous, massive, gigantic]
    examples:
      - "They built a {t} {thing} next to the {place}."
      - "It was a {t} surprise for {person}."
    handedness: [both]
    poses:
      a: {both: {pos: [0.30, -0.15, 0.22], palm: in, fingers: fwd, hand: flat}}
      b: {both: {pos: [0.26, -0.46, 0.26], palm: in, fingers: fwd, hand: flat}}
    stroke: [a, b]
    segment_s: 0.45
    hold: [0.3, 0.6]

  - name: wide
    category: iconic
    family: big
    description: Both flat hands palm down sweeping apart at chest height, showing width.
    meanings: [wide, broad, vast]
    triggers: [wide, broad, vast, spacious]
    examples:
      - "The {place} is really {t:wide|spacious} inside."
      - "They have a {t:wide|broad|vast} choice of {thing}s."
    handedness: [both]
    poses:
      a: {both: {pos: [0.36, -0.10, 0.22], palm: down, fingers: fwd, hand: flat}}
      b: {both: {pos: [0.28, -0.46, 0.24], palm: down, fingers: fwd_out, hand: flat}}
    stroke: [a, b]
    segment_s: 0.5

  - name: small
    category: iconic
    family: small
    description: Both hands, palms facing, brought close together to show something small.
    meanings: [small, little, compact]
    triggers: [small, little, compact, mini]
    examples:
      - "It's a {t} {thing}, it fits in my pocket."
      - "We stayed in a {t:small|little} {place} by the sea."
    handedness: [both]
    poses:
      a: {both: {pos: [0.32, -0.16, 0.16], palm: in, fingers: fwd, hand: soft}}
      b: {both: {pos: [0.32, -0.07, 0.16], palm: in, fingers: fwd, hand: soft}}
    stroke: [a, b]
    segment_s: 0.4

  - name: narrow
    category: iconic
    family: small
    description: Both vertical flat hands close together, showing a narrow gap.
    meanings: [narrow, tight, thin]
    triggers: [narrow, tight, thin, slim]
    examples:
      - "The street to the {place} is very {t}."
      - "That {thing} is too {t} for me."
    handedness: [both]
    poses:
      a: {both: {pos: [0.32, -0.16, 0.26], palm: in, fingers: up, hand: flat}}
      b: {both: {pos: [0.32, -0.07, 0.26], palm: in, fingers: up, hand: flat}}
    stroke: [a, b]
    segment_s: 0.4

  - name: tiny_pinch
    category: iconic
    family: small
    description: Thumb and index almost touching in front of the face, a tiny amount.
    meanings: [a little bit, tiny, slightly]
    triggers: [a little bit, a tiny bit, slightly, just a bit]
    examples:
      - "Can you move the {thing} {t} to the left?"
      - "I'm {t} tired after the {place}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.30, -0.14, 0.34], palm: in, fingers: up, hand: pinch}}
    stroke: [a]
    hold: [0.5, 0.9]

  - name: tall
    category: iconic
    family: high
    description: Flat hand palm down rising to above head height, showing something tall.
    meanings: [tall, towering, a tall person]
    triggers: [tall, towering, this tall, taller]
    examples:
      - "My brother is really {t:tall} now."
      - "There's a {t:tall|towering} {thing} in front of the {place}."
      - "He is {t:taller} than me."
      - "My nephew is {t:this tall}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.28, -0.26, 0.30], palm: down, fingers: fwd, hand: flat}}
      b: {right: {pos: [0.26, -0.26, 0.52], palm: down, fingers: fwd, hand: flat}}
    stroke: [a, b]
    segment_s: 0.45

  - name: high
    category: iconic
    family: high
    description: Flat hand palm down lifted to a high level in front.
    meanings: [high, up high, a high level]
    triggers: [high, up high, higher, at the top]
    examples:
      - "Prices at the {place} are very {t:high}."
      - "Put the {thing} {t:up high|higher}."
      - "The {thing} is {t:at the top} of the list."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.32, -0.22, 0.28], palm: down, fingers: fwd, hand: flat}}
      b: {right: {pos: [0.30, -0.22, 0.52], palm: down, fingers: fwd, hand: flat}}
    stroke: [a, b]
    segment_s: 0.4

  - name: short_height
    category: iconic
    family: low
    description: Flat hand palm down held low at the side, patting down, showing a short height.
    meanings: [short, a small child, knee-high]
    triggers: [short, a kid, knee-high, tiny child]
    examples:
      - "I knew {person} when she was {t:a kid|knee-high}."
      - "The wall around the {place} is quite {t:short}."
      - "He was just a {t:tiny child} then."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.24, -0.30, 0.02], palm: down, fingers: fwd, hand: flat}}
      b: {right: {pos: [0.24, -0.30, -0.02], palm: down, fingers: fwd, hand: flat}}
    stroke: [a, b]
    repeat: [1, 2]
    segment_s: 0.22

  - name: low
    category: iconic
    family: low
    description: Flat hand palm down pressing down to a low level.
    meanings: [low, down low, a low level]
    triggers: [low, down low, lower, at the bottom]
    examples:
      - "Keep your voice {t:low|down low} in the {place}."
      - "The battery of the {thing} is {t:low}."
      - "Put it {t:lower|down low}, please."
      - "The {thing} is {t:at the bottom} of the box."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.30, -0.22, 0.18], palm: down, fingers: fwd, hand: flat}}
      b: {right: {pos: [0.30, -0.24, -0.02], palm: down, fingers: fwd, hand: flat}}
    stroke: [a, b]
    segment_s: 0.4

  - name: round
    category: iconic
    family: round
    description: Both hands tracing the outline of a circle from top to bottom.
    meanings: [round, a circle, circular]
    triggers: [round, circular, rounded, a circle]
    examples:
      - "The table at the {place} is {t:round|circular}."
      - "It's a {t:round|rounded|circular} {thing}, about this big."
      - "We sat in {t:a circle}."
    handedness: [both]
    poses:
      a: {both: {pos: [0.32, -0.09, 0.34], palm: down_in, fingers: fwd, hand: soft}}
      b: {both: {pos: [0.30, -0.26, 0.22], palm: in, fingers: fwd, hand: soft}}
      c: {both: {pos: [0.32, -0.08, 0.08], palm: up_in, fingers: fwd, hand: soft}}
    stroke: [a, b, c]
    segment_s: 0.32

  - name: circle_draw
    category: iconic
    family: round
    description: Index finger drawing a circle in the air in front.
    meanings: [circle, cycle, loop]
    triggers: [cycle, loop, go around, ring]
    examples:
      - "The bus does a {t:loop|cycle} around the {place}."
      - "It's a {t:loop|cycle}, you end where you started."
      - "The path will {t:go around} the {place}."
      - "We sat in a {t:ring} at the {place}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.38, -0.16, 0.32], palm: down, fingers: fwd, hand: point}}
      b: {right: {pos: [0.38, -0.25, 0.23], palm: down, fingers: fwd, hand: point}}
      c: {right: {pos: [0.38, -0.16, 0.14], palm: down, fingers: fwd, hand: point}}
      d: {right: {pos: [0.38, -0.07, 0.23], palm: down, fingers: fwd, hand: point}}
    stroke: [a, b, c, d, a]
    segment_s: 0.2

  - name: ball
    category: iconic
    family: round
    description: Both cupped hands facing each other as if holding a ball.
    meanings: [ball, sphere, globe]
    triggers: [ball, sphere, globe, a melon]
    examples:
      - "The kids played with a {t:ball|sphere|globe} at the {place}."
      - "It's shaped like a {t:ball|sphere|globe}."
      - "She carried {t:a melon} to the {place}."
    handedness: [both]
    poses:
      a: {both: {pos: [0.32, -0.12, 0.20], palm: in, fingers: fwd_up, hand: cup}}
      b: {both: {pos: [0.33, -0.13, 0.22], palm: in, fingers: fwd_up, hand: cup}}
    stroke: [a, b, a]
    segment_s: 0.3

  - name: long
    category: iconic
    family: long
    description: Pinched hands starting together and pulling apart, stretching a long line.
    meanings: [long, lengthy, stretched]
    triggers: [long, lengthy, a long way, stretch]
    examples:
      - "It was a {t:long|lengthy} trip to the {place}."
      - "It's {t:a long way} to the {place}."
      - "Let me {t:stretch} the {thing} a bit."
    handedness: [both]
    poses:
      a: {both: {pos: [0.34, -0.07, 0.20], palm: in, fingers: fwd, hand: pinch}}
      b: {both: {pos: [0.30, -0.42, 0.20], palm: in, fingers: fwd, hand: pinch}}
    stroke: [a, b]
    segment_s: 0.55

  - name: wave_like
    category: iconic
    family: wave_like
    description: Flat hand palm down moving sideways in an undulating wave.
    meanings: [waves, wavy, ups and downs]
    triggers: [waves, wavy, ups and downs, ripples]
    examples:
      - "The sea near the {place} had big {t:waves}."
      - "My week had lots of {t:ups and downs}."
      - "Her hair is {t:wavy}."
      - "The lake had small {t:ripples}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.34, -0.04, 0.18], palm: down, fingers: fwd, hand: flat}}
      b: {right: {pos: [0.36, -0.14, 0.25], palm: down_fwd, fingers: fwd_up, hand: flat}}
      c: {right: {pos: [0.36, -0.24, 0.16], palm: down_back, fingers: fwd_down, hand: flat}}
      d: {right: {pos: [0.34, -0.34, 0.23], palm: down_fwd, fingers: fwd_up, hand: flat}}
    stroke: [a, b, c, d]
    segment_s: 0.28

  - name: rising
    category: iconic
    family: rising
    description: Palm-up hand rising steadily, showing an increase.
    meanings: [increase, growth, going up]
    triggers: [increase, grow, rise, go up]
    examples:
      - "Sales at the {place} will {t} this year."
      - "Watch the prices {t:rise|go up} in spring."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.32, -0.18, 0.06], palm: up, fingers: fwd, hand: soft}}
      b: {right: {pos: [0.30, -0.20, 0.40], palm: up, fingers: fwd, hand: soft}}
    stroke: [a, b]
    segment_s: 0.55

  - name: falling
    category: iconic
    family: falling
    description: Palm-down hand sinking steadily, showing a decrease.
    meanings: [decrease, drop, going down]
    triggers: [decrease, drop, fall, go down]
    examples:
      - "The temperature will {t} {time}."
      - "Prices at the {place} might {t} soon."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.30, -0.20, 0.38], palm: down, fingers: fwd, hand: soft}}
      b: {right: {pos: [0.32, -0.20, 0.04], palm: down, fingers: fwd, hand: soft}}
    stroke: [a, b]
    segment_s: 0.55

  - name: flat
    category: iconic
    family: flat
    description: Palm-down flat hand sweeping horizontally, showing a flat surface.
    meanings: [flat, smooth, level]
    triggers: [flat, smooth, level, even]
    examples:
      - "The road to the {place} is completely {t}."
      - "Make the {thing} nice and {t:flat|smooth|even}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.34, -0.04, 0.14], palm: down, fingers: fwd, hand: flat}}
      b: {right: {pos: [0.34, -0.36, 0.14], palm: down, fingers: fwd, hand: flat}}
    stroke: [a, b]
    segment_s: 0.55

  - name: heavy
    category: iconic
    family: heavy
    description: Both cupped palms up sinking as if carrying something heavy.
    meanings: [heavy, weight, a burden]
    triggers: [heavy, weighs a ton, a burden, so much weight]
    examples:
      - "This {thing} is really {t:heavy}."
      - "This {thing} {t:weighs a ton}."
      - "Carrying it to the {place} was {t:a burden}."
      - "There is {t:so much weight} in this {thing}."
    handedness: [both]
    poses:
      a: {both: {pos: [0.30, -0.16, 0.22], palm: up, fingers: fwd, hand: cup}}
      b: {both: {pos: [0.30, -0.18, 0.06], palm: up, fingers: fwd, hand: cup}}
    stroke: [a, b]
    segment_s: 0.45

  - name: box
    category: iconic
    family: box
    description: Both flat vertical hands marking the sides of a box and moving down.
    meanings: [box, square, package]
    triggers: [box, square, package, parcel]
    examples:
      - "A {t:box|package|parcel} arrived at the {place} {time}."
      - "Put the {thing} in the {t:box}."
      - "The room is {t:square}."
    handedness: [both]
    poses:
      a: {both: {pos: [0.32, -0.16, 0.28], palm: in, fingers: fwd, hand: flat}}
      b: {both: {pos: [0.32, -0.16, 0.10], palm: in, fingers: fwd, hand: flat}}
    stroke: [a, b]
    segment_s: 0.4

  - name: zigzag
    category: iconic
    family: zigzag
    description: Index finger drawing a zigzag line downwards.
    meanings: [zigzag, winding, back and forth]
    triggers: [zigzag, winding, back and forth, twisty]
    examples:
      - "The path up to the {place} is {t:winding|twisty}."
      - "The road goes {t:zigzag|back and forth} up the hill."
      - "He walked {t:back and forth} through the {place}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.36, -0.06, 0.34], palm: down, fingers: fwd, hand: point}}
      b: {right: {pos: [0.38, -0.24, 0.28], palm: down, fingers: fwd, hand: point}}
      c: {right: {pos: [0.36, -0.06, 0.22], palm: down, fingers: fwd, hand: point}}
      d: {right: {pos: [0.38, -0.24, 0.16], palm: down, fingers: fwd, hand: point}}
    stroke: [a, b, c, d]
    segment_s: 0.22

  - name: fast
    category: iconic
    family: fast
    description: Flat vertical hand swiping quickly to the side.
    meanings: [fast, quickly, in a flash]
    triggers: [fast, quickly, in a flash, speed]
    examples:
      - "The train to the {place} is really {t:fast}."
      - "She fixed the {thing} {t:fast|quickly|in a flash}."
      - "The {thing} has a lot of {t:speed}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.30, -0.05, 0.22], palm: in, fingers: fwd, hand: flat}}
      b: {right: {pos: [0.36, -0.40, 0.22], palm: fwd_in, fingers: fwd_out, hand: flat}}
    stroke: [a, b]
    tempo: [1.3, 1.7]
    segment_s: 0.2

  - name: slow
    category: iconic
    family: slow
    description: Palm-down hand gliding slowly sideways.
    meanings: [slow, slowly, little by little]
    triggers: [slow, slowly, little by little, at a snail's pace]
    examples:
      - "Walk {t:slowly} through the {place}."
      - "The {thing} moves {t:slowly|at a snail's pace}."
      - "The {thing} is really {t:slow}."
      - "We got better {t:little by little}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.32, -0.10, 0.16], palm: down, fingers: fwd, hand: soft}}
      b: {right: {pos: [0.34, -0.30, 0.14], palm: down, fingers: fwd, hand: soft}}
    stroke: [a, b]
    tempo: [0.55, 0.75]
    segment_s: 0.5

  - name: near
    category: iconic
    family: near
    description: Hand with the palm towards the body pulling in close to the chest.
    meanings: [near, close by, nearby]
    triggers: [near, close by, nearby, around the corner]
    examples:
      - "The {place} is {t}, a short walk."
      - "Keep the {thing} {t:near|close by}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.34, -0.16, 0.22], palm: back, fingers: up, hand: soft}}
      b: {right: {pos: [0.26, -0.12, 0.20], palm: back, fingers: up, hand: soft}}
    stroke: [a, b]
    segment_s: 0.4

  - name: peak
    category: iconic
    family: peak
    description: Both hands rising to meet at the fingertips above, forming a roof or peak.
    meanings: [mountain, peak, roof]
    triggers: [mountain, peak, roof, summit]
    examples:
      - "We climbed the {t:mountain|peak|summit} near the {place}."
      - "From the {t}, you can see everything."
    handedness: [both]
    poses:
      a: {both: {pos: [0.30, -0.20, 0.26], palm: in, fingers: up, hand: flat}}
      b: {both: {pos: [0.30, -0.10, 0.40], palm: in_down, fingers: up_in, hand: flat}}
    stroke: [a, b]
    segment_s: 0.5

  - name: rain
    category: iconic
    family: rain
    description: Both hands with fluttering fingers moving down, depicting rain.
    meanings: [rain, snow, drops falling]
    triggers: [rain, raining, snow, drizzle]
    examples:
      - "It might {t:rain|snow} at the {place} {time}."
      - "Bring a {thing}, it's {t:raining}."
      - "There's {t:drizzle|rain|snow} coming."
    handedness: [both]
    poses:
      a: {both: {pos: [0.30, -0.18, 0.40], palm: down, fingers: fwd, hand: claw}}
      b: {both: {pos: [0.32, -0.20, 0.28], palm: down, fingers: fwd, hand: soft}}
      c: {both: {pos: [0.32, -0.20, 0.16], palm: down, fingers: fwd, hand: claw}}
    stroke: [a, b, c]
    segment_s: 0.3

  - name: cut
    category: iconic
    family: cut
    description: Edge of the flat hand chopping down, as if cutting.
    meanings: [cut, slice, chop]
    triggers: [cut, slice, chop, cut off]
    examples:
      - "Please {t:cut|slice|chop} the {thing} in half."
      - "They had to {t:cut|cut off} the tree behind the {place}."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.34, -0.12, 0.32], palm: in, fingers: fwd, hand: flat}}
      b: {right: {pos: [0.36, -0.12, 0.10], palm: in, fingers: fwd, hand: flat}}
    stroke: [a, b]
    segment_s: 0.22

  - name: spin
    category: iconic
    family: spin
    description: Raised index finger circling horizontally, showing a turn or spin.
    meanings: [spin, turn around, rotate]
    triggers: [spin, turn around, rotate, twirl]
    examples:
      - "The dancers {t:spin|twirl|turn around} at the {place}."
      - "Just {t:rotate} the {thing} a little."
    handedness: [right, left]
    poses:
      a: {right: {pos: [0.24, -0.20, 0.50], palm: fwd, fingers: up, hand: point}}
      b: {right: {pos: [0.30, -0.13, 0.52], palm: fwd, fingers: up, hand: point}}
      c: {right: {pos: [0.36, -0.20, 0.50], palm: fwd, fingers: up, hand: point}}
      d: {right: {pos: [0.30, -0.27, 0.52], palm: fwd, fingers: up, hand: point}}
    stroke: [a, b, c, d, a]
    segment_s: 0.18
