"""Quickstart: prompt an (offline) planner for a category and validate its answer, no API key.

Run: python examples/quickstart.py [CATEGORY] [IMAGE]
"""

from __future__ import annotations

import sys

import prompt2craft as p2c


def main(category: str = "truck", image: str | None = None) -> p2c.PlanResult:
    prompt = p2c.build_prompt(category, image)  # text + image parts for the LLM
    backend = p2c.get_backend("offline")  # swap for a real provider with one string later
    answer = backend.complete(prompt.to_request())
    result = p2c.parse_plan(answer.text)  # format validation against the default scene
    print(result.report)
    if result.ok:
        print(result.plan)
    else:  # what a re-prompt with feedback would send back
        print(prompt.with_feedback(answer.text, result.report).text[-500:])
    return result


if __name__ == "__main__":
    main(*sys.argv[1:3])
