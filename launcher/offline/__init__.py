"""Offline stand-ins, so that faea runs end to end with no key and no network: the model APIs of the
three hosts (`messages`: Anthropic's Messages API for Claude Code, `responses`: OpenAI's Responses API
for Codex, `gemini`: Gemini's ``streamGenerateContent``), each played by a policy; the environment that
points each real CLI at its fake (`hosts`), with strace's proof that nothing left the machine
(`network`); one fake for a batch of conversations (`conversations`); a real ``faea serve --transport
http`` in a subprocess with MCP clients for it (`served`) and its live view's event stream (`events`).

The tests and the benches both run on these, so they ship: nothing in bench/ imports tests/.
"""
