from heli_twin.run import main


def test_fidelity_table_all_pass(capsys):
    assert main(["fidelity"]) == 0
    out = capsys.readouterr().out
    assert "FAIL" not in out and "checks pass" in out


def test_unknown_subcommand_exits_2_with_one_line(capsys):
    assert main(["bogus"]) == 2
    err = capsys.readouterr().err
    assert "fidelity" in err and "Traceback" not in err and err.count("\n") == 1


def test_unknown_option_exits_2(capsys):
    assert main(["fidelity", "--profile", "mars"]) == 2
    assert "paper" in capsys.readouterr().err
