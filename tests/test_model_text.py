"""Landmark-name reading: case, articles, typos, merged words and partial names."""
from ltl_parser_node.text import LANDMARK_TOKEN, LandmarkMatcher, encode_text, osa_distance, words

NAMES = {
    "at_harvard": ["Harvard"],
    "at_harvard_square": ["Harvard Square"],
    "at_harvard_bookstore": ["Harvard Bookstore"],
    "at_jackson_building": ["Jackson Building"],
    "at_edgerton_house": ["Edgerton House"],
    "at_toscanini_s": ["Toscanini's"],
    "at_war_memorial": ["War Memorial"],
    "at_slavery_memorial": ["Slavery Memorial"],
}
MATCHER = LandmarkMatcher(NAMES)


def mentioned(text: str) -> list[str]:
    return encode_text(text, MATCHER).mentioned


def test_words_are_lower_case_ascii_without_apostrophes():
    assert words("Café Toscanini's, Busch-Reisinger & 36th Street!") == [
        "cafe", "toscaninis", "busch", "reisinger", "&", "36th", "st"]


def test_exact_names_in_any_case_and_the_longest_name_wins():
    assert mentioned("from HARVARD SQUARE go to harvard") == ["at_harvard_square", "at_harvard"]


def test_typos_transpositions_and_merged_or_split_words_are_read():
    assert mentioned("start at Jackson Bulding, then Edgerton Huose") == [
        "at_jackson_building", "at_edgerton_house"]
    assert mentioned("go to the Harvard Book Store") == ["at_harvard_bookstore"]
    assert mentioned("stop at Toscaninis") == ["at_toscanini_s"]


def test_a_distinctive_part_of_a_name_is_read_but_a_shared_one_is_not():
    assert mentioned("walk to the Jackson and then to Edgerton") == [
        "at_jackson_building", "at_edgerton_house"]
    assert mentioned("fly to the memorial") == []


def test_a_leading_article_does_not_make_a_partial_name_longer():
    # "the National" is a part of The National Library's name, "National Theatre" of the
    # theatre's: the two words that name a landmark win over the article
    matcher = LandmarkMatcher({"at_theatre": ["Finnish National Theatre"],
                               "at_library": ["The National Library of Finland"]})
    assert encode_text("go to the National Theatre, then the national library",
                       matcher).mentioned == ["at_theatre", "at_library"]


def test_a_number_ending_one_name_is_not_read_as_a_typo_in_the_next():
    # "6 Garden 7" is one deletion from "Garden 7"; the 6 belongs to Diner 6 (and with two
    # diners, "Diner" alone names neither)
    matcher = LandmarkMatcher({"at_diner_6": ["Diner 6"], "at_diner_9": ["Diner 9"],
                               "at_garden_7": ["Garden 7"], "at_moen": ["Moen"]})
    enc = encode_text("go to Diner 6, Garden 7 and the Moen", matcher)
    assert enc.mentioned == ["at_diner_6", "at_garden_7", "at_moen"]
    assert enc.tokens[:4] == ("go", "to", LANDMARK_TOKEN, LANDMARK_TOKEN)


def test_ordinary_words_are_not_taken_for_names():
    assert mentioned("go left then straight up the road past the house") == []


def test_mentions_become_one_placeholder_each():
    enc = encode_text("From Harvard Square go to the Edgerton house.", MATCHER)
    assert enc.tokens == ("from", LANDMARK_TOKEN, "go", "to", "the", LANDMARK_TOKEN)
    assert enc.landmarks[1] == "at_harvard_square" and enc.landmarks[5] == "at_edgerton_house"
    assert enc.inexact == (False,) * 6


def test_osa_distance_counts_a_transposition_as_one_edit():
    assert osa_distance("house", "huose") == 1
    assert osa_distance("kitten", "sitting") == 3


def test_abbreviations_and_ampersands_read_as_the_full_words():
    matcher = LandmarkMatcher({"at_36th_st": ["36th St"],
                               "at_noodles_company": ["Noodles & Company"]})
    assert encode_text("from 36th Street go to Noodles and Company", matcher).mentioned == [
        "at_36th_st", "at_noodles_company"]


def test_ways_of_saying_keep_away_read_as_avoid_but_names_and_stops_do_not():
    for text in ("keeping clear of the War Memorial", "without ever touching the War Memorial",
                 "make sure you never enter the War Memorial", "bypassing War Memorial",
                 "stay away from War Memorial", "please don't fly over the War Memorial"):
        tokens = encode_text(text, MATCHER).tokens
        assert "avoid" in tokens and tokens[-1] == LANDMARK_TOKEN, (text, tokens)
        assert not {"clear", "touching", "enter", "bypassing", "away", "fly"} & set(tokens)
    assert encode_text("pass Harvard without stopping", MATCHER).tokens == (
        "pass", LANDMARK_TOKEN, "without", "stopping")
    keep_out = LandmarkMatcher({"at_keep_out_fence": ["Keep Out Fence"]})
    assert encode_text("go to the Keep Out Fence", keep_out).tokens == (
        "go", "to", "the", LANDMARK_TOKEN)
