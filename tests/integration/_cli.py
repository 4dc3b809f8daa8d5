"""What the command-line tests share: ``calibrate`` run in this process."""

from checkvalve.cli import main


def run(capsys, *argv):
    """``calibrate *argv`` (each argument as text): the exit code, stdout and stderr."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err
