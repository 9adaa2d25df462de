"""cProfile of ``decide()`` on a built database: one strategy, the first test rooms, 300 trials.

    python docs/results/speed/profile_decide.py sqlite:///paper.db neo 3 > profile.txt

Runs the rooms once unprofiled (numba's cache loaded, the strategy prepared), then profiled;
prints the 25 functions of most own time. The same command on the tree before the kernels
(``PYTHONPATH=/path/to/that/tree``, from a folder outside both trees) gives the other side.
"""

from __future__ import annotations

import cProfile
import pstats
import sys
from typing import Any

from fleetrec.experiment.data import load_experiment_data
from fleetrec.experiment.trials import BankOutcome
from formats import stream
from recommend import RecommenderConfig, RoomHistory, build_strategy, decide
from server.db import create_db_engine


def main(url: str, name: str, rooms: int) -> None:
    engine = create_db_engine(url)
    data = load_experiment_data(engine, rooms)
    config = RecommenderConfig()
    strategy = build_strategy(name, config, config.predictor(data.R))

    def run() -> Any:
        for a in range(rooms):
            bank = BankOutcome(data.bank[a], stream(0, data.test_ids[a], 1))
            h = RoomHistory(data.R.shape[1])
            for t in range(1, 301):
                arm = decide(strategy, config, data.test_names[a], t, h).arm
                h.update(arm, bank(arm, t - 1))

    run()
    prof = cProfile.Profile()
    prof.enable()
    run()
    prof.disable()
    pstats.Stats(prof, stream=sys.stdout).sort_stats("tottime").print_stats(25)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]))
