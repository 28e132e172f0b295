"""Register a custom format-stage validator in a few lines and see it reject a plan.

Run: python examples/custom_validator.py
"""

from __future__ import annotations

import prompt2craft as p2c
from prompt2craft.stages.validation import ValidationContext


class NoLongerThan200mm(p2c.Validator):
    """Every part fits a 200 mm print bed."""

    stage = "format"

    def check(self, context: ValidationContext) -> p2c.StageReport:
        failures = []
        for part in context.plan:
            obj = context.scene[part.available_obj]
            if max(obj.dimensions) > 200:
                failures.append(
                    p2c.Failure(
                        code="format.part_too_long",
                        message=f"part {part.name!r} uses {obj.name} ({max(obj.dimensions):g} mm); "
                        f"choose an object of at most 200 mm",
                        location=f"part {part.name!r}",
                    )
                )
        return p2c.StageReport(stage="format", failures=tuple(failures))


def main() -> p2c.PlanResult:
    p2c.validators.register("lab.print_bed.v1", NoLongerThan200mm)
    try:
        # Registering makes the validator known; naming it makes it run.
        checks = [*p2c.DEFAULT_VALIDATORS["format"], "lab.print_bed.v1"]
        result = p2c.parse_plan(p2c.get_category("bus").template_json(), validators=checks)
    finally:
        p2c.validators.unregister("lab.print_bed.v1")
    print(result.report)
    return result


if __name__ == "__main__":
    main()
