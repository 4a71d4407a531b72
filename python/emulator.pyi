class RunResult:
    @property
    def counts(self) -> npt.NDArray[np.int32]: ...
    @property
    def trace(self) -> npt.NDArray[np.uint8]: ...
    @property
    def report(self) -> dict[str, Any]: ...
    @property
    def readout(self) -> npt.NDArray[np.float64] | None: ...
    @property
    def readout_trace(self) -> npt.NDArray[np.float64] | None: ...

class Emulator:
    def __init__(
        self,
        program: Program,
        timing: str = "cycle",
        energy_profile: str = "davies2018",
        threads: int = 1,
        reset: str = "staggered",
        board: str = "kapoho_bay",
    ) -> None: ...
    def run(
        self,
        events: npt.ArrayLike,
        html: PathLike | None = None,
        html_inferences: int = 100,
        lengths: npt.ArrayLike | None = None,
        batch: int = 64,
    ) -> RunResult: ...
    @property
    def program(self) -> Program: ...
