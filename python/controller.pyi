class Controller:
    def __init__(
        self,
        program: Program,
        seed: int = 1,
        timing: str = "cycle",
        energy_profile: str = "davies2018",
        reset: str = "staggered",
        action_noise: float = 0.0,
        full_precision_rates: bool = False,
    ) -> None: ...
    def act(self, state: npt.ArrayLike) -> tuple[float, float]: ...
    def act_on_spikes(self, spikes: npt.ArrayLike) -> tuple[float, float]: ...
    def last(self) -> dict[str, Any]: ...
    def report(self) -> dict[str, Any]: ...
    @property
    def num_inputs(self) -> int: ...
    @property
    def timesteps(self) -> int: ...
    @property
    def program(self) -> Program: ...

class StatesResult:
    @property
    def counts(self) -> npt.NDArray[np.int32]: ...
    @property
    def actions(self) -> npt.NDArray[np.float64]: ...
    @property
    def layer_spikes(self) -> npt.NDArray[np.int64] | None: ...
    @property
    def report(self) -> dict[str, Any]: ...
    @property
    def lanes(self) -> int: ...

def run_states(
    program: Program,
    states: npt.ArrayLike,
    *,
    seed: int = 1,
    timing: str = "cycle",
    energy_profile: str = "davies2018",
    reset: str = "staggered",
    action_noise: float = 0.0,
    full_precision_rates: bool = False,
    batch: int = 64,
    trace_layers: bool = False,
) -> StatesResult: ...
