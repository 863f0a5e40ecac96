"""Looking at labelled episodes: contact sheets and annotated videos."""

import cv2

from ehil.data.inspect import annotated_video, contact_sheet, main
from ehil.data.label import label_dataset


def test_contact_sheet_and_annotated_video(dataset, tmp_path):
    lab = tmp_path / "lab"
    r = label_dataset(dataset, lab, 8, [1, 3, 9, 18], 0.0)
    eid = r.episodes.episode_id[0]
    sheet = cv2.imread(str(contact_sheet(dataset, lab, eid, tmp_path / "sheet.png", n=8, cols=4)))
    # 64x48 frames enlarged 5x, a caption band under each, two rows of four.
    assert sheet.shape == (2 * (48 * 5 + 34), 4 * 64 * 5, 3)
    video = annotated_video(dataset, lab, eid, tmp_path / "pour.mp4")
    cap = cv2.VideoCapture(str(video))
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    cap.release()
    assert n == (r.labels.episode_id == eid).sum()


def test_cli_names_an_unknown_episode(dataset, tmp_path, capsys):
    lab = tmp_path / "lab"
    label_dataset(dataset, lab, 8, [1, 3, 9, 18], 0.0)
    code = main(["no_such_episode", "--out", str(tmp_path / "x.png"), "--dataset", str(dataset), "--labels", str(lab)])
    assert code == 2 and "no_such_episode" in capsys.readouterr().err
