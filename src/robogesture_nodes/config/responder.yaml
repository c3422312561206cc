# responder node parameters (robogesture_nodes/responder_node.py; docs/DIALOGUE.md).
# Start: install/robogesture_nodes/lib/robogesture_nodes/responder --ros-args --params-file config/responder.yaml
responder:
  ros__parameters:
    backend: embedded         # embedded (rules + tagged templates, no service) | chat_endpoint
    seed: 0                   # embedded: the reply choice is deterministic for seed, turn and text
    max_repeat_prompts: 2     # "say it again" replies to unintelligible speech in a row; then silence
    # chat_endpoint: any OpenAI-compatible server (POST {endpoint_url}/chat/completions); off by default.
    # On failure or timeout the embedded reply is used (logged, counted on /diagnostics).
    endpoint_url: http://127.0.0.1:8000/v1
    endpoint_model: qwen3-4b-instruct
    endpoint_api_key_env: ""  # name of an environment variable holding a bearer token ("" = none)
    endpoint_timeout: 2.0     # s
    endpoint_max_tokens: 80
    endpoint_temperature: 0.7
    history_turns: 4          # previous turns sent with each request
    system_prompt: ""         # "" = the paper's prompt (robogesture.dialogue.responder.SYSTEM_PROMPT)
    # tag -> gesture style, published on /dialogue/style with each reply (amplitude: motion scale,
    # tempo: speed factor; the speaker also speaks at this tempo). Parallel lists.
    style_tags:      [chat, excited, warm, angry, sad, surprised, calm, thinking]
    style_amplitude: [1.0,  1.3,     0.9,  1.25,  0.7, 1.2,       0.75, 0.8]
    style_tempo:     [1.0,  1.2,     0.9,  1.15,  0.8, 1.1,       0.85, 0.9]
    diagnostics_period: 1.0   # s
