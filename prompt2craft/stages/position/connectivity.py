"""The ``connectivity.v1`` validator: the connections join all parts into one assembly."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

from prompt2craft.model.reports import Failure, StageReport
from prompt2craft.stages.validation import ValidationContext, Validator, ValidatorStage, validators
from prompt2craft.suggest import quoted

if TYPE_CHECKING:
    from prompt2craft.model.rules import Rule


class ConnectivityCheck(Validator):
    """All parts form one assembly graph (``position.disconnected`` names the separate groups).

    Parts that touch without a declared connection do not count: the graph is the declared
    connections, as in the paper, so every part must be connected to the rest explicitly.
    """

    stage: ClassVar[ValidatorStage] = "position"

    def rules(self) -> tuple[Rule, ...]:
        """The one-assembly rule."""
        from prompt2craft.model.rules import Rule

        return (
            Rule(
                ("position.disconnected",),
                "One assembly: the declared connections must join every part into one craft "
                "(position.disconnected); parts that only touch are not connected.",
            ),
        )

    def check(self, context: ValidationContext) -> StageReport:
        """Find the connected groups of ``context.assembly`` (or of the plan, before placement)."""
        if context.assembly is not None:
            groups = context.assembly.groups()
        else:
            from prompt2craft.model.assembly import connected_groups

            plan = context.plan
            groups = connected_groups(plan.names, [(p.name, c.to_part) for p, c in plan.edges()])
        measurements = {"groups": len(groups)}
        if len(groups) <= 1:
            return StageReport(stage="position", measurements=measurements)
        main, *others = sorted(groups, key=len, reverse=True)
        listed = "; ".join(f"[{quoted(group)}]" for group in groups)
        message = (
            f"The parts form {len(groups)} separate groups that no connection joins: {listed}. "
            f"A craft is one assembly: connect each smaller group to the largest one (e.g. give "
            f"'{others[0][0]}' a Surface or Inserted connection to a part of "
            f"[{quoted(main, limit=5)}]), or remove the parts that do not belong."
        )
        failure = Failure(
            code="position.disconnected",
            message=message,
            details={"groups": groups},
        )
        return StageReport(stage="position", failures=(failure,), measurements=measurements)


validators.register("connectivity.v1", ConnectivityCheck)
