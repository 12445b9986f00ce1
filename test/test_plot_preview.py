"""docs/experiments/plot_preview.py: four runs of one case, the figure written.

X1 at 0.5 s, nominal path: the blended preview leaves the path by less than (19) in both
forms (measured whole-run e_max, weighted / hierarchical: (19) 1.7e-4 / 1.7e-4 m, blended
6.8e-6 / 4.1e-6 m), and every run comes to rest.
"""
from script_loader import load_script


def test_blended_preview_is_nearer_the_path_and_the_figure_is_written(tmp_path):
    mod = load_script('docs/experiments/plot_preview.py')
    runs = mod.measure('X1', 0.5, 0)
    for form in mod.FORMS:
        nominal, blended = runs[form, 'nominal'][3], runs[form, 'blended'][3]
        assert nominal['finished'] and blended['finished']
        assert blended['e_max'] < 0.5 * nominal['e_max'], (form, blended, nominal)
    out = tmp_path / 'preview.png'
    mod.plot(runs, 'X1 at 0.5 s', str(out))
    assert out.stat().st_size > 10_000
