# Lexicon of the template script generator (robogesture.data.scripts). A semantic-centric
# utterance is [opener] + one or two gesture carriers (a class's `examples`, with {t} = one of its
# triggers) joined by connectors + [tail]; a beat-centric utterance is two to four neutral
# clauses. Slots {thing} {place} {person} {time} are filled from the lists below (per scenario for
# things and places). Emotion tags: a class's `emotion` if it has one, else drawn from `emotions`.

emotions: [neutral, happy, excited, calm, sad, surprised, angry, sincere]
emotion_weights: [0.3, 0.18, 0.1, 0.12, 0.08, 0.08, 0.06, 0.08]

scenarios:
  cafe:
    things: [coffee, croissant, menu, cake, sandwich, cup of tea, muffin, receipt]
    places: [cafe, counter, terrace, bakery, kitchen]
  museum:
    things: [painting, statue, map, ticket, guidebook, sculpture, poster]
    places: [museum, gallery, exhibition hall, gift shop, entrance]
  school:
    things: [homework, notebook, lesson, textbook, exam, project, pencil]
    places: [classroom, library, school, playground, lab]
  office:
    things: [report, meeting, laptop, presentation, contract, budget, schedule]
    places: [office, meeting room, lobby, reception, elevator]
  travel:
    things: [suitcase, passport, ticket, train, map, camera, backpack]
    places: [airport, station, hotel, beach, old town, harbour]
  home:
    things: [sofa, garden, dinner, present, lamp, blanket, bicycle]
    places: [kitchen, living room, garden, garage, house]
  shopping:
    things: [jacket, shoes, bag, phone, watch, gift, umbrella]
    places: [market, mall, shop, supermarket, bookstore]
  sports:
    things: [ball, race, match, medal, bike, trophy, jersey]
    places: [stadium, gym, park, pool, field]
  hospital:
    things: [medicine, appointment, form, wheelchair, glass of water]
    places: [hospital, waiting room, pharmacy, clinic, front desk]
  party:
    things: [cake, balloon, music, present, song, candle, dance]
    places: [party, hall, rooftop, restaurant, club]

persons: [Anna, Tom, my sister, our teacher, the manager, Grandma, David, Mia, the driver, my friend, Lucas, the doctor, Emma, the kids, Mr. Chen, Sofia]
times: [today, tomorrow, tonight, this morning, next week, on Friday, after lunch, right now, later today, this weekend, at noon, in the evening]

openers: ["Well,", "So,", "Okay,", "You know,", "Listen,", "Honestly,", "Oh,", "Alright,", "Look,", "Actually,", "By the way,", "Hmm,", "Right,", "I mean,", "Guess what,"]
opener_rate: 0.35
connectors: [". ", ", and ", ". Also, ", ". Then ", ". But ", "! ", ", so ", ". Anyway, ", "; "]
tails:
  - "That's what I heard from {person}."
  - "We can talk about it {time}."
  - "I'll tell {person} about it."
  - "It reminded me of the {place}."
  - "Let me know what you think."
  - "I really mean that."
  - "At least that's my impression."
  - "I wasn't expecting that at all."
  - "See you at the {place} {time}."
  - "Thanks for listening to me."
  - "That's the whole story."
  - "We'll see how it goes."
tail_rate: 0.3

# neutral clauses for the beat-centric corpus (and as padding); no gesture is performed on them
neutral:
  - "I went to the {place} {time} to pick up the {thing}."
  - "{person} told me the {thing} was ready."
  - "We spent most of the afternoon at the {place}."
  - "The {thing} arrived a little earlier than planned."
  - "It has been a busy week at the {place}."
  - "I think {person} will join us {time}."
  - "The weather was nice, so we walked to the {place}."
  - "There was a long line in front of the {place}."
  - "{person} brought the {thing} with them."
  - "We talked for hours about the {thing}."
  - "The {place} opens at nine in the morning."
  - "I have never seen a {thing} like that before."
  - "Let's meet at the {place} {time}."
  - "The {thing} was on sale at the {place}."
  - "I should call {person} about the {thing}."
  - "Most people arrived at the {place} by car."
  - "My phone battery died at the {place}."
  - "We waited for {person} near the {place}."
  - "The {thing} needs a bit more work."
  - "I usually go to the {place} {time}."
  - "They are renovating the {place} this year."
  - "{person} forgot the {thing} at home again."
  - "I read an article about the {place} {time}."
  - "The staff at the {place} were very friendly."
  - "We had to reschedule the {thing}."
  - "I will send you the details {time}."
  - "The {place} was quieter than usual."
  - "It took us twenty minutes to find the {place}."
  - "{person} recommended the {thing} to me."
  - "I am still thinking about the {thing}."
  - "We could take the bus to the {place}."
  - "The new {thing} looks quite different."
  - "Nobody at the {place} knew the answer."
  - "I'll write down the address of the {place}."
  - "The {thing} costs about twenty dollars."
  - "We stayed at the {place} until closing time."
  - "{person} was already at the {place} when I arrived."
  - "I changed my plans for {time}."
  - "The music at the {place} was a bit loud."
  - "I'd like to see the {thing} again."
  - "The {place} is only a few minutes from here."
  - "We took a lot of photos at the {place}."
  - "I heard {person} is moving to a new {place}."
  - "The {thing} was exactly where we left it."
  - "Traffic was slow on the way to the {place}."
  - "{person} asked about the {thing} {time}."
  - "I keep the {thing} in the drawer."
  - "The {place} was full of students."
  - "We ordered the {thing} online."
  - "It started getting dark at the {place}."
  - "I found an old {thing} in the attic."
  - "The meeting about the {thing} went on for a while."
  - "We should check the opening hours of the {place}."
  - "{person} and I met at the {place} years ago."
  - "The {thing} came with a small card."
  - "I am going back to the {place} {time}."
  - "There is a new café next to the {place}."
  - "{person} fixed the {thing} in ten minutes."
  - "We have enough time before the {thing} starts."
  - "I told {person} to bring the {thing}."
